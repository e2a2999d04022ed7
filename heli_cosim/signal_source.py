"""The HeliSignals FMU's contract: its variables, its modelDescription, and
the mapping from a scenario's signals to its parameters.

HeliSignals (C, ``fmu_src/signals``) makes a system self-contained: in an SSP
package it produces the references (with two derivatives) and the
disturbances that our Python master otherwise evaluates itself.  It supports
the closed-form kinds (``constant``, ``none``, ``sine`` with at most three
terms, ``step``); a ``table`` signal cannot be exported.
"""

from __future__ import annotations

from typing import Dict, List
from xml.sax.saxutils import quoteattr

from .scenario import Scenario
from .signals import Constant, Signal, Sine, SmoothStep, Table, Zero

__all__ = ["CHANNELS", "OUTPUTS", "FIELDS", "GUID", "parameters_for", "model_description", "unsupported"]

GUID = "{0e6f4c2a-93b1-4d57-8a2e-5c1f7b9d3e60}"  # must match fmu_src/signals/sources/model.h
CHANNELS = ("theta_ref", "phi_ref", "d_pitch", "d_yaw")
OUTPUTS = (("theta_ref", "rad"), ("phi_ref", "rad"), ("theta_ref_dot", "rad/s"), ("phi_ref_dot", "rad/s"),
           ("theta_ref_ddot", "rad/s2"), ("phi_ref_ddot", "rad/s2"), ("d_pitch", "rad/s2"),
           ("d_yaw", "rad/s2"))
MAX_TERMS = 3
# (field, type, description); order = value-reference order inside a channel (model.h)
FIELDS = (("kind", "Integer", "0 constant (= offset), 1 sum of up to three sines, 2 smoothed step"),
          ("offset", "Real", "constant value, sine offset or step initial value"),
          *((f"amplitude_{k}", "Real", f"amplitude of sine term {k}") for k in (1, 2, 3)),
          *((f"omega_{k}", "Real", f"angular frequency of sine term {k} [rad/s]") for k in (1, 2, 3)),
          *((f"phase_{k}", "Real", f"phase of sine term {k} [rad]") for k in (1, 2, 3)),
          ("final", "Real", "step final value"),
          ("time", "Real", "step start time [s]"),
          ("rise_time", "Real", "step duration [s]"))
_UNITS = {"theta_ref": "rad", "phi_ref": "rad", "d_pitch": "rad/s2", "d_yaw": "rad/s2"}


def _channel_signals(scenario: Scenario) -> Dict[str, Signal]:
    return {"theta_ref": scenario.references["theta"], "phi_ref": scenario.references["phi"],
            "d_pitch": scenario.disturbances["pitch"], "d_yaw": scenario.disturbances["yaw"]}


def _scenario_key(channel: str) -> str:
    return {"theta_ref": "reference.theta", "phi_ref": "reference.phi", "d_pitch": "disturbance.pitch",
            "d_yaw": "disturbance.yaw"}[channel]


def unsupported(scenario: Scenario) -> List[str]:
    """Problems that keep this scenario's signals out of HeliSignals (key paths)."""
    out = []
    for channel, sig in _channel_signals(scenario).items():
        key = _scenario_key(channel)
        if isinstance(sig, Sine) and len(sig.terms) > MAX_TERMS:
            out.append(f"{key}: {len(sig.terms)} sine terms; the signal source FMU takes at most {MAX_TERMS}")
        elif not isinstance(sig, (Zero, Constant, Sine, SmoothStep)):
            kind = "table" if isinstance(sig, Table) else "filtered_step"
            out.append(f"{key}: kind '{kind}' cannot be exported (the signal source FMU has the kinds "
                       "constant, none, sine and step)")
    return out


def parameters_for(scenario: Scenario) -> Dict[str, object]:
    """HeliSignals parameter values reproducing the scenario's signals."""
    values: Dict[str, object] = {}
    for channel, sig in _channel_signals(scenario).items():
        p = {f"{channel}_kind": 0, f"{channel}_offset": 0.0}
        if isinstance(sig, Constant):
            p[f"{channel}_offset"] = sig.value
        elif isinstance(sig, Sine):
            p[f"{channel}_kind"] = 1
            p[f"{channel}_offset"] = sig.offset
            for k, (a, w, ph) in enumerate(sig.terms, start=1):
                p.update({f"{channel}_amplitude_{k}": a, f"{channel}_omega_{k}": w, f"{channel}_phase_{k}": ph})
        elif isinstance(sig, SmoothStep):
            p.update({f"{channel}_kind": 2, f"{channel}_offset": sig.initial, f"{channel}_final": sig.final,
                      f"{channel}_time": sig.time, f"{channel}_rise_time": sig.rise_time})
        values.update(p)
    return values


def model_description() -> str:
    """The modelDescription.xml of HeliSignals (variables in value-reference order)."""
    rows = []
    index = 0
    outputs_idx = []
    for vr, (name, unit) in enumerate(OUTPUTS):
        index += 1
        outputs_idx.append(index)
        what = name.replace("_ref_ddot", " reference, second derivative").replace("_ref_dot", " reference, first derivative") \
            .replace("_ref", " reference").replace("d_", "disturbance ")
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="output" '
                    f'variability="continuous" initial="calculated" description={quoteattr(what)}>'
                    f'<Real unit="{unit}"/></ScalarVariable>')
    vr = len(OUTPUTS)
    for channel in CHANNELS:
        for field, typ, desc in FIELDS:
            index += 1
            name = f"{channel}_{field}"
            if typ == "Integer":
                body = '<Integer start="0" min="0" max="2"/>'
            else:
                start = "1" if field == "rise_time" else "0"
                attrs = f'start="{start}"'
                if field in ("offset", "final") or field.startswith("amplitude"):
                    attrs += f' unit="{_UNITS[channel]}"'
                elif field.startswith("omega"):
                    attrs += ' unit="rad/s" min="0"'
                elif field.startswith("phase"):
                    attrs += ' unit="rad"'
                elif field == "time":
                    attrs += ' unit="s"'
                elif field == "rise_time":
                    attrs += ' unit="s" min="1e-12"'
                body = f"<Real {attrs}/>"
            rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="parameter" '
                        f'variability="fixed" initial="exact" description={quoteattr(f"{channel}: {desc}")}>'
                        f'{body}</ScalarVariable>')
            vr += 1
    n_out = len(OUTPUTS)
    # Initial outputs depend on every parameter of their channel (and the start time).
    first_param = n_out + 1
    width = len(FIELDS)
    def deps(ch):
        start = first_param + ch * width
        return " ".join(str(i) for i in range(start, start + width))
    channel_of = [0, 1, 0, 1, 0, 1, 2, 3]
    initial = "\n".join(f'      <Unknown index="{i}" dependencies="{deps(channel_of[i - 1])}"/>' for i in outputs_idx)
    outputs = "\n".join(f'      <Unknown index="{i}" dependencies=""/>' for i in outputs_idx)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="HeliSignals" guid="{GUID}"
  description="Reference (value, rate, acceleration) and disturbance sources for the 2-DOF helicopter: constant, up to three sines, or a smoothed quintic step per channel"
  author="heli-cosim" version="1.0" generationTool="heli-cosim" variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="HeliSignals" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="heli_signals.c"/>
      <File name="fmi2_glue.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logAll" description="All messages"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="40" stepSize="0.001"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
    <InitialUnknowns>
{initial}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''
