"""The C FMUs' contract, read from their variable tables.

Each C model's ``model.h`` holds one table, ``MODEL_VARIABLES(X)`` (see
``fmu_src/c_common/model_api.h``).  :func:`read_model` expands it with the C
preprocessor, exactly as the compiler sees it; :func:`model_description`
writes the FMI 2.0 ``modelDescription.xml`` from it and
:func:`model_description_fmi3` the FMI 3.0 one (with
:func:`build_description`, the FMI 3.0 ``sources/buildDescription.xml``), so
that value references, defaults, types, units and ranges cannot disagree
between the binaries and their descriptions, nor between the two FMI
versions.  :func:`table1_header` writes ``table1.h``, the plant's Table 1
defaults, from the controllers' nominal model.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence
from xml.sax.saxutils import quoteattr

from . import scratch
from .errors import BuildError
from .paths import SOURCE_ROOT

__all__ = ["CVariable", "CModel", "read_model", "model_description", "model_description_fmi3", "build_description",
           "table1_header", "UNIT_DEFINITIONS", "GLUE_SOURCES", "FMI3_TYPES"]

def _unit_table() -> Dict[str, Dict[str, int]]:
    """The SI base-unit exponents of every unit an FMU declares: the one table,
    ``UNITS`` of ``fmu_src/common/heli_fmu_common.py`` (which the Python FMUs
    use), read as a literal, never imported (the FMUs' modules must not enter
    this process's ``sys.modules``)."""
    tree = ast.parse((SOURCE_ROOT / "common" / "heli_fmu_common.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["UNITS"]:
            return {unit: {base: int(e) for base, e in exps.items()}
                    for unit, exps in ast.literal_eval(node.value).items()}
    raise BuildError("fmu_src/common/heli_fmu_common.py defines no UNITS table")


UNIT_DEFINITIONS: Dict[str, Dict[str, int]] = _unit_table()
# The shared glue each FMI version compiles beside a model's own files (fmu_src/c_common/).
GLUE_SOURCES: Dict[int, tuple] = {2: ("glue_core.c", "fmi2_glue.c"), 3: ("glue_core.c", "fmi3_glue.c")}
# The FMI 3.0 type of each table type (scalars only).
FMI3_TYPES: Dict[str, str] = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


@dataclass(frozen=True)
class CVariable:
    """One row of a C model's variable table."""

    name: str
    value_reference: int
    causality: str  # "input", "output", "parameter"
    type: str  # "Real", "Integer", "Boolean"
    start: float
    unit: str
    min: str
    max: str
    depends_on: tuple  # names of the parameters an output's initial value depends on
    description: str


@dataclass(frozen=True)
class CModel:
    name: str
    guid: str  # the FMI 2.0 guid and the FMI 3.0 instantiationToken
    description: str
    source_files: tuple  # the model's own C files (MODEL_SOURCE_FILES)
    variables: tuple  # CVariable, in value-reference order
    output_initial: str = "calculated"  # MODEL_OUTPUT_INITIAL: "calculated" or "exact" (outputs start at start)

    def sources(self, fmi_version: int) -> tuple:
        """Every C file the FMU of ``fmi_version`` (2 or 3) compiles: the model's and the shared glue."""
        return self.source_files + GLUE_SOURCES[fmi_version]


def _compiler() -> str:
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate.split()[0]):
            return candidate
    raise BuildError("no C compiler found (set CC, or install gcc or clang)")


_STUB = r'''#include "model.h"
#define HC_STR2(x) #x
#define HC_STR(x) HC_STR2(x)
#define HC_ROW(name, causality, type, start, unit, min, max, deps, description) \
    @@(#name, #causality, #type, HC_STR(start), unit, min, max, deps, description)
HC_META(MODEL_NAME, MODEL_GUID, MODEL_DESCRIPTION, MODEL_SOURCE_FILES, MODEL_OUTPUT_INITIAL)
MODEL_VARIABLES(HC_ROW)
'''


def read_model(include_dirs: Sequence[Path]) -> CModel:
    """Expand ``model.h`` (found in ``include_dirs``, with ``model_api.h`` and,
    for the plant, ``table1.h``) and return its table."""
    with scratch.temporary_folder("cmodel_") as tmp:
        stub = Path(tmp) / "table.c"
        stub.write_text(_STUB.replace("HC_META", "@@META"))
        cmd = [*_compiler().split(), "-E", "-P", *(f"-I{d}" for d in include_dirs), str(stub)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"reading the variable table failed: {proc.stderr.strip()}")
    text = " ".join(proc.stdout.split("\n"))
    chunks = [c.strip() for c in text.split("@@") if c.strip()]
    meta_chunk = next(c for c in chunks if c.startswith("META"))
    name, guid, description, sources, output_initial = ast.literal_eval(meta_chunk[len("META"):])
    if output_initial not in ("calculated", "exact"):
        raise BuildError(f"{name}: MODEL_OUTPUT_INITIAL must be \"calculated\" or \"exact\", got {output_initial!r}")
    rows = [ast.literal_eval(c) for c in chunks if not c.startswith("META") and c.startswith("(")]
    variables = []
    for vr, (vname, causality, vtype, start, unit, vmin, vmax, deps, desc) in enumerate(rows):
        variables.append(CVariable(vname, vr, causality.lower(), vtype.capitalize(), float(ast.literal_eval(start)),
                                   unit, vmin, vmax, tuple(deps.split()), desc))
    return CModel(name, guid, description, tuple(sources.split()), tuple(variables), output_initial)


def _number_text(x: float, integer: bool) -> str:
    """The shortest text that reads back as ``x`` (``24``, ``0.0215``)."""
    return str(int(x)) if integer or float(x).is_integer() else repr(float(x))


def _start_text(v: CVariable) -> str:
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return _number_text(v.start, v.type == "Integer")


def _units(model: CModel, extra=()) -> List[str]:
    return sorted({v.unit for v in model.variables if v.unit} | set(extra), key=list(UNIT_DEFINITIONS).index)


def _unit_definitions(model: CModel, extra=()) -> str:
    return "\n".join(f'    <Unit name="{u}"><BaseUnit '
                     + " ".join(f'{k}="{e}"' for k, e in UNIT_DEFINITIONS[u].items()) + "/></Unit>"
                     for u in _units(model, extra))


def _default_experiment(default_experiment: Optional[Mapping[str, float]]) -> str:
    exp = {"startTime": 0, "stopTime": 40, "stepSize": 0.001, **(default_experiment or {})}
    return " ".join(f'{k}="{v}"' for k, v in exp.items())


def _log_categories(version: int) -> str:
    return "\n".join(f'    <Category name="{name}" description="Messages with status fmi{version}{status}"/>'
                      for name, status in (("logStatusWarning", "Warning"), ("logStatusDiscard", "Discard"),
                                           ("logStatusError", "Error"), ("logStatusFatal", "Fatal"))) \
        + '\n    <Category name="logAll" description="All messages"/>'


def _typed_attributes(v: CVariable, model: CModel) -> str:
    """start (not for calculated outputs), unit, min, max, as the table gives them."""
    calculated = v.causality == "output" and model.output_initial == "calculated"
    attrs = "" if calculated else f' start="{_start_text(v)}"'
    attrs += f' unit="{v.unit}"' if v.unit else ""
    attrs += f' min="{v.min}"' if v.min else ""
    attrs += f' max="{v.max}"' if v.max else ""
    return attrs


def _causality_attributes(v: CVariable, model: CModel) -> str:
    variability = "fixed" if v.causality == "parameter" else "continuous"
    initial = {"parameter": ' initial="exact"', "output": f' initial="{model.output_initial}"'}.get(v.causality, "")
    return f'causality="{v.causality}" variability="{variability}"{initial}'


def _definitions_and_variables(model: CModel, fmi: int, rows: List[str], default_experiment,
                               extra_units=()) -> str:
    """The part both versions' descriptions share: units, log categories, the
    default experiment and the variables (``rows``)."""
    nl = "\n"
    return f'''  <UnitDefinitions>
{_unit_definitions(model, extra_units)}
  </UnitDefinitions>
  <LogCategories>
{_log_categories(fmi)}
  </LogCategories>
  <DefaultExperiment {_default_experiment(default_experiment)}/>
  <ModelVariables>
{nl.join(rows)}
  </ModelVariables>'''


def _initial_unknowns(rows: str) -> str:
    """FMI 2.0's InitialUnknowns, absent when no output is calculated (the schema wants one Unknown at least)."""
    return f"    <InitialUnknowns>\n{rows}\n    </InitialUnknowns>\n" if rows else ""


def model_description(model: CModel, default_experiment: Mapping[str, float] = None) -> str:
    """The FMI 2.0 Co-Simulation ``modelDescription.xml`` of ``model``."""
    index = {v.name: i for i, v in enumerate(model.variables, start=1)}
    rows: List[str] = []
    for v in model.variables:
        rows.append(f'    <ScalarVariable name="{v.name}" valueReference="{v.value_reference}" '
                    f'{_causality_attributes(v, model)} '
                    f'description={quoteattr(v.description)}><{v.type}{_typed_attributes(v, model)}/></ScalarVariable>')
    outputs = [v for v in model.variables if v.causality == "output"]
    out_xml = "\n".join(f'      <Unknown index="{index[v.name]}" dependencies=""/>' for v in outputs)
    calculated = outputs if model.output_initial == "calculated" else []
    init_xml = "\n".join(f'      <Unknown index="{index[v.name]}" dependencies="'
                         + " ".join(str(index[d]) for d in v.depends_on) + '"/>' for v in calculated)
    sources = "\n".join(f'      <File name="{f}"/>' for f in model.sources(2))
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model.name}" guid="{model.guid}"
  description={quoteattr(model.description)}
  author="heli-cosim" version="1.0" generationTool="heli-cosim" variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{model.name}" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
{sources}
    </SourceFiles>
  </CoSimulation>
{_definitions_and_variables(model, 2, rows, default_experiment)}
  <ModelStructure>
    <Outputs>
{out_xml}
    </Outputs>
{_initial_unknowns(init_xml)}  </ModelStructure>
</fmiModelDescription>
'''


def model_description_fmi3(model: CModel, default_experiment: Mapping[str, float] = None) -> str:
    """The FMI 3.0 Co-Simulation ``modelDescription.xml`` of ``model``: the same
    variables, value references, defaults, units and ranges as
    :func:`model_description`, as FMI 3.0 scalars (:data:`FMI3_TYPES`), and
    the independent variable FMI 3.0 requires, ``time`` [s], with the value
    reference after the table's (``fmi3_glue.c`` serves it).  The
    ModelStructure refers to value references, not indices, as FMI 3.0 does."""
    by_name = {v.name: v for v in model.variables}
    rows: List[str] = [f'    <Float64 name="time" valueReference="{len(model.variables)}" causality="independent" '
                       'variability="continuous" description="Simulation time" unit="s"/>']
    for v in model.variables:
        if v.type not in FMI3_TYPES:
            raise BuildError(f"{model.name}: variable {v.name} has type {v.type}, which the C glue does not serve")
        rows.append(f'    <{FMI3_TYPES[v.type]} name="{v.name}" valueReference="{v.value_reference}" '
                    f'{_causality_attributes(v, model)} description={quoteattr(v.description)}'
                    f'{_typed_attributes(v, model)}/>')
    outputs = [v for v in model.variables if v.causality == "output"]
    out_xml = "\n".join(f'    <Output valueReference="{v.value_reference}" dependencies=""/>' for v in outputs)
    calculated = outputs if model.output_initial == "calculated" else []
    init_xml = "\n".join(f'    <InitialUnknown valueReference="{v.value_reference}" dependencies="'
                         + " ".join(str(by_name[d].value_reference) for d in v.depends_on) + '"/>'
                         for v in calculated)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{model.name}" instantiationToken="{model.guid}"
  description={quoteattr(model.description)}
  author="heli-cosim" version="1.0" generationTool="heli-cosim" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="{model.name}" needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true"
    providesDirectionalDerivatives="false" providesAdjointDerivatives="false" providesPerElementDependencies="false"
    canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false"
    mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"
    providesEvaluateDiscreteStates="false"/>
{_definitions_and_variables(model, 3, rows, default_experiment, ("s",))}
  <ModelStructure>
{out_xml}
{init_xml}
  </ModelStructure>
</fmiModelDescription>
'''


def build_description(model: CModel) -> str:
    """The FMI 3.0 ``sources/buildDescription.xml`` of ``model`` (FMI 3.0 lists
    a source FMU's files there, not in the modelDescription)."""
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in model.sources(3))
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{model.name}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
    <Library name="m" external="true" description="the C maths library (libm; part of the C runtime on Windows)"/>
  </BuildConfiguration>
</fmiBuildDescription>
'''


def table1_header(nominal: Mapping[str, float]) -> str:
    """``table1.h``: the plant's Table 1 defaults as ``TABLE1_<name>`` macros [SI]."""
    lines = ["/* Generated by heli-cosim's build from fmu_src/common/heli_nominal.py (paper Table 1, SI units). */",
             "#ifndef TABLE1_H", "#define TABLE1_H"]
    lines += [f"#define TABLE1_{k} {float(v)!r}" for k, v in nominal.items()]
    return "\n".join(lines + ["#endif", ""])
