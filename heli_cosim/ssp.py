"""Export a scenario as an SSP 1.0 package that runs without our master.

``<name>.ssp`` is a zip with ``SystemStructure.ssd`` and the three FMUs under
``resources/``: ``HeliController``, ``HeliPlant`` and ``HeliSignals`` (which
produces the references with their derivatives and the disturbances, so the
system is self-contained).  The scenario's parameters become inline
parameter bindings; the default experiment carries start and stop time, and
the communication step as the Open Simulation Platform's
``FixedStepAlgorithm`` annotation (``baseStepSize`` [s]), which libcosim
reads.

Connections are the closed loop of the master, expressed as plain
output -> input links; a tool stepping every FMU in parallel (libcosim)
runs them Jacobi-style, one communication step of delay on every link.

The components are the FMUs of the scenario's ``fmi_version``: the FMI 2.0
set, or the FMI 3.0 twins under the same names (the SSD is the same text).
Ecos runs both; libcosim 0.0.6 (libcosimpy) refuses an FMI 3.0 FMU
("Unsupported FMI version").
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Dict, List, Mapping, Tuple
from xml.sax.saxutils import quoteattr

from .errors import InputError
from .fileio import atomic_write
from .fmu import FmuFile
from .fmuset import FmuSet
from .names import PLANT_FMU, SIGNALS_FMU
from .scenario import Scenario, check_overrides
from .signal_source import parameters_for, unsupported

__all__ = ["export_ssp", "is_our_package", "CONNECTIONS", "COMPONENTS", "PARAMETER_SET", "COUPLING_NOTICE"]

# Every component's inline parameter set has this one name: libcosim applies
# inline bindings whatever their name, Ecos applies the set named at
# initialisation (EcosSimulation.init(parameter_set=PARAMETER_SET)) to every
# component that has one of that name.
PARAMETER_SET = "scenario"

COMPONENTS = {"controller": "HeliController", "plant": PLANT_FMU, "signals": SIGNALS_FMU}


def _components(scenario: Scenario) -> Dict[str, str]:
    return {**COMPONENTS, "controller": scenario.controller_fmu}

# (start element, start connector, end element, end connector)
CONNECTIONS: Tuple[Tuple[str, str, str, str], ...] = (
    *(("plant", v, "controller", v) for v in ("theta", "phi", "theta_dot", "phi_dot")),
    *(("signals", v, "controller", v) for v in ("theta_ref", "phi_ref", "theta_ref_dot", "phi_ref_dot",
                                                 "theta_ref_ddot", "phi_ref_ddot")),
    ("signals", "d_pitch", "plant", "d_pitch"),
    ("signals", "d_yaw", "plant", "d_yaw"),
    ("controller", "Vp", "plant", "Vp"),
    ("controller", "Vy", "plant", "Vy"),
)

_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
       'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


def _value_xml(var_type: str, value) -> str:
    if var_type == "Boolean":
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    if var_type == "Integer":
        return f'<ssv:Integer value="{int(value)}"/>'
    return f'<ssv:Real value="{float(value)!r}"/>'


def _component_xml(name: str, fmu: FmuFile, parameters: Dict[str, object]) -> str:
    lines = [f'      <ssd:Component name="{name}" source="resources/{fmu.model_identifier}.fmu">',
             "        <ssd:Connectors>"]
    connected = []
    for start, sc, end, ec in CONNECTIONS:
        if start == name:
            connected.append((sc, "output"))
        if end == name:
            connected.append((ec, "input"))
    for var, kind in dict(connected).items():
        lines.append(f'          <ssd:Connector name="{var}" kind="{kind}"><ssc:Real/></ssd:Connector>')
    lines.append("        </ssd:Connectors>")
    if parameters:
        lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                  "            <ssd:ParameterValues>",
                  f'              <ssv:ParameterSet version="1.0" name="{PARAMETER_SET}">',
                  "                <ssv:Parameters>"]
        for pname, value in parameters.items():
            lines.append(f"                  <ssv:Parameter name={quoteattr(pname)}>"
                         f"{_value_xml(fmu.variables[pname].type, value)}</ssv:Parameter>")
        lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                  "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                  "        </ssd:ParameterBindings>"]
    lines.append("      </ssd:Component>")
    return "\n".join(lines)


def system_structure(scenario: Scenario, files: Dict[str, FmuFile]) -> str:
    """The SystemStructure.ssd text for ``scenario``."""
    params = {"controller": dict(scenario.controller), "plant": dict(scenario.plant),
              "signals": parameters_for(scenario)}
    elements = "\n".join(_component_xml(n, files[n], params[n]) for n in _components(scenario))
    connections = "\n".join(
        f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
        for a, b, c, d in CONNECTIONS)
    t_stop = scenario.start_time + scenario.n_steps * scenario.step_size
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_NS} name={quoteattr(scenario.name)} version="1.0" generationTool="heli-cosim">
  <ssd:System name="helicopter" description={quoteattr(scenario.description or scenario.name)}>
    <ssd:Elements>
{elements}
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="{scenario.start_time!r}" stopTime="{t_stop!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{scenario.step_size!r}"/>
        </osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
'''


def is_our_package(path) -> bool:
    """True for an SSP package that :func:`export_ssp` wrote (what ``export-ssp --out`` may replace)."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile, ValueError, EOFError):
        return False
    return "SystemStructure.ssd" in names and f"resources/{PLANT_FMU}.fmu" in names


COUPLING_NOTICE = ("simulation.coupling is \"gauss-seidel\", but a package's connections are plain links, which "
                   "libcosim and Ecos step in parallel (Jacobi: one communication step of delay on every link); "
                   "compare their results with this scenario run with coupling = \"jacobi\"")


def export_ssp(scenario: Scenario, fmu_paths: Mapping[str, Path], out_path: Path) -> Path:
    """Write ``out_path`` (an .ssp zip) with the FMUs of ``fmu_paths``, which
    are of the scenario's ``fmi_version`` (an FMU of the other version is an
    :class:`~heli_cosim.errors.FmuLoadError` naming it);
    :class:`~heli_cosim.errors.InputError` listing every problem
    (unsupported signals, bad parameters) before anything is written."""
    problems: List[str] = [f"{scenario.source or '<scenario>'}: {p}" for p in unsupported(scenario)]
    components = _components(scenario)
    with FmuSet(fmu_paths, scenario.fmi_version) as fmus:
        files = {comp: fmus.file(model) for comp, model in components.items()}
        try:
            check_overrides(scenario, {"plant": files["plant"], "controller": files["controller"]})
        except InputError as exc:
            problems += exc.problems
        if problems:
            raise InputError(problems)
        ssd = system_structure(scenario, files)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out_path, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        for model in components.values():
            zf.write(fmu_paths[model], f"resources/{model}.fmu")
    return out_path
