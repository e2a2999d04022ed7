"""The C FMUs' contract, read from their variable tables.

Each C model's ``model.h`` holds one table, ``MODEL_VARIABLES(X)`` (see
``fmu_src/c_common/fmi2_model.h``).  :func:`read_model` expands it with the C
preprocessor, exactly as the compiler sees it, and :func:`model_description`
writes the FMI 2.0 ``modelDescription.xml`` from it, so that value
references, defaults, types, units and ranges cannot disagree between the
binary and its description.  :func:`table1_header` writes ``table1.h``, the
plant's Table 1 defaults, from the controllers' nominal model.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Mapping, Sequence
from xml.sax.saxutils import quoteattr

from . import scratch
from .errors import BuildError

__all__ = ["CVariable", "CModel", "read_model", "model_description", "table1_header", "UNIT_DEFINITIONS"]

# SI base-unit exponents of every unit a C model may declare.
UNIT_DEFINITIONS: Dict[str, Dict[str, int]] = {
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2}, "kg.m2": {"kg": 1, "m": 2}, "kg": {"kg": 1}, "m": {"m": 1},
    "s": {"s": 1}, "m/s2": {"m": 1, "s": -2}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/V": {"s": 1, "A": 1},
}
_META = ("MODEL_NAME", "MODEL_GUID", "MODEL_DESCRIPTION", "MODEL_SOURCE_FILES")


@dataclass(frozen=True)
class CVariable:
    """One row of a C model's variable table."""

    name: str
    value_reference: int
    causality: str  # "input", "output", "parameter"
    type: str  # "Real", "Integer"
    start: float
    unit: str
    min: str
    max: str
    depends_on: tuple  # names of the parameters an output's initial value depends on
    description: str


@dataclass(frozen=True)
class CModel:
    name: str
    guid: str
    description: str
    source_files: tuple
    variables: tuple  # CVariable, in value-reference order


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
HC_META(MODEL_NAME, MODEL_GUID, MODEL_DESCRIPTION, MODEL_SOURCE_FILES)
MODEL_VARIABLES(HC_ROW)
'''


def read_model(include_dirs: Sequence[Path]) -> CModel:
    """Expand ``model.h`` (found in ``include_dirs``, with ``fmi2_model.h`` and,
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
    name, guid, description, sources = ast.literal_eval(meta_chunk[len("META"):])
    rows = [ast.literal_eval(c) for c in chunks if not c.startswith("META") and c.startswith("(")]
    variables = []
    for vr, (vname, causality, vtype, start, unit, vmin, vmax, deps, desc) in enumerate(rows):
        variables.append(CVariable(vname, vr, causality.lower(), vtype.capitalize(), float(ast.literal_eval(start)),
                                   unit, vmin, vmax, tuple(deps.split()), desc))
    return CModel(name, guid, description, tuple(sources.split()), tuple(variables))


def _number_text(x: float, integer: bool) -> str:
    """The shortest text that reads back as ``x`` (``24``, ``0.0215``)."""
    return str(int(x)) if integer or float(x).is_integer() else repr(float(x))


def model_description(model: CModel, default_experiment: Mapping[str, float] = None) -> str:
    """The FMI 2.0 Co-Simulation ``modelDescription.xml`` of ``model``."""
    index = {v.name: i for i, v in enumerate(model.variables, start=1)}
    units = sorted({v.unit for v in model.variables if v.unit}, key=list(UNIT_DEFINITIONS).index)
    rows: List[str] = []
    for v in model.variables:
        variability = "fixed" if v.causality == "parameter" else "continuous"
        initial = {"parameter": ' initial="exact"', "output": ' initial="calculated"'}.get(v.causality, "")
        attrs = "" if v.causality == "output" else f' start="{_number_text(v.start, v.type == "Integer")}"'
        attrs += f' unit="{v.unit}"' if v.unit else ""
        attrs += f' min="{v.min}"' if v.min else ""
        attrs += f' max="{v.max}"' if v.max else ""
        rows.append(f'    <ScalarVariable name="{v.name}" valueReference="{v.value_reference}" '
                    f'causality="{v.causality}" variability="{variability}"{initial} '
                    f'description={quoteattr(v.description)}><{v.type}{attrs}/></ScalarVariable>')
    outputs = [v for v in model.variables if v.causality == "output"]
    out_xml = "\n".join(f'      <Unknown index="{index[v.name]}" dependencies=""/>' for v in outputs)
    init_xml = "\n".join(f'      <Unknown index="{index[v.name]}" dependencies="'
                         + " ".join(str(index[d]) for d in v.depends_on) + '"/>' for v in outputs)
    unit_xml = "\n".join(f'    <Unit name="{u}"><BaseUnit '
                         + " ".join(f'{k}="{e}"' for k, e in UNIT_DEFINITIONS[u].items()) + "/></Unit>"
                         for u in units)
    sources = "\n".join(f'      <File name="{f}"/>' for f in model.source_files)
    exp = {"startTime": 0, "stopTime": 40, "stepSize": 0.001, **(default_experiment or {})}
    nl = "\n"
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
  <UnitDefinitions>
{unit_xml}
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logAll" description="All messages"/>
  </LogCategories>
  <DefaultExperiment {" ".join(f'{k}="{v}"' for k, v in exp.items())}/>
  <ModelVariables>
{nl.join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{out_xml}
    </Outputs>
    <InitialUnknowns>
{init_xml}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''


def table1_header(nominal: Mapping[str, float]) -> str:
    """``table1.h``: the plant's Table 1 defaults as ``TABLE1_<name>`` macros [SI]."""
    lines = ["/* Generated by heli-cosim's build from fmu_src/common/heli_nominal.py (paper Table 1, SI units). */",
             "#ifndef TABLE1_H", "#define TABLE1_H"]
    lines += [f"#define TABLE1_{k} {float(v)!r}" for k, v in nominal.items()]
    return "\n".join(lines + ["#endif", ""])
