"""The mapping from a scenario's signals to the parameters of the HeliSignals
FMU (its variables are declared in ``fmu_src/signals/sources/model.h``).

HeliSignals (C, ``fmu_src/signals``) makes a system self-contained: in an SSP
package it produces the references (with two derivatives) and the
disturbances that our Python master otherwise evaluates itself.  It supports
the closed-form kinds (``constant``, ``none``, ``sine`` with at most three
terms, ``step``); a ``table`` signal cannot be exported.
"""

from __future__ import annotations

from typing import Dict, List

from .names import REFERENCE_SIGNALS
from .scenario import Scenario
from .signals import Constant, Signal, Sine, SmoothStep, Table, Zero

__all__ = ["CHANNELS", "OUTPUTS", "parameters_for", "unsupported"]

CHANNELS = ("theta_ref", "phi_ref", "d_pitch", "d_yaw")
OUTPUTS = REFERENCE_SIGNALS + ("d_pitch", "d_yaw")  # HeliSignals' outputs, in value-reference order
MAX_TERMS = 3
def _channel_signals(scenario: Scenario) -> Dict[str, Signal]:
    return {"theta_ref": scenario.references["pitch"], "phi_ref": scenario.references["yaw"],
            "d_pitch": scenario.disturbances["pitch"], "d_yaw": scenario.disturbances["yaw"]}


def _scenario_key(channel: str) -> str:
    return {"theta_ref": "reference.pitch", "phi_ref": "reference.yaw", "d_pitch": "disturbance.pitch",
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
