"""HeliSignals.fmu (C) reproduces heli_cosim.signals for every closed-form kind."""

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from heli_cosim.fmu import FmuFile
from heli_cosim.scenario import parse_scenario
from heli_cosim.signal_source import OUTPUTS, parameters_for, unsupported


@pytest.fixture(scope="module")
def signals_file(fmus):
    with FmuFile(fmus["HeliSignals"], "HeliSignals") as f:
        yield f


SCENARIO = {
    "simulation": {"start_time": 0.5, "stop_time": 6.5, "step_size": 0.01},
    "reference": {"pitch": {"kind": "sine", "offset": 0.05,
                            "terms": [{"amplitude": 0.1, "omega": 1.0, "phase": 0.2},
                                      {"amplitude": -0.05, "omega": 3.0},
                                      {"amplitude": 0.02, "omega": 0.5, "phase": -1.0}]},
                  "yaw": {"kind": "step", "initial": 0.1, "final": 0.5, "time": 1.0, "rise_time": 2.0}},
    "disturbance": {"pitch": {"kind": "constant", "value": -0.3}, "yaw": {"kind": "none"}},
}


def test_matches_python_signals(signals_file):
    scenario = parse_scenario(SCENARIO)
    inst = signals_file.instantiate("sig")
    try:
        inst.call("setupExperiment", startTime=0.5)
        inst.set(parameters_for(scenario))
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
        names = list(OUTPUTS)
        rows = [inst.get_real(names)]
        for n in range(scenario.n_steps):
            inst.fmu.doStep(0.5 + n * 0.01, 0.01)
            rows.append(inst.get_real(names))
    finally:
        inst.free()
    got = np.array(rows)
    t = 0.5 + np.arange(scenario.n_steps + 1) * 0.01
    th = scenario.references["pitch"].evaluate(t)
    ph = scenario.references["yaw"].evaluate(t)
    expected = np.column_stack([th[0], ph[0], th[1], ph[1], th[2], ph[2],
                                scenario.disturbances["pitch"].evaluate(t)[0], np.zeros_like(t)])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.ptp(got[:, 1]) == pytest.approx(0.4)  # the step happened


def test_unsupported_signals_are_named(tmp_path):
    (tmp_path / "r.csv").write_text("time,value\n0,0\n1,1\n")
    data = {"simulation": {"stop_time": 1.0, "step_size": 0.001},
            "reference": {"pitch": {"kind": "table", "file": "r.csv"}},
            "disturbance": {"yaw": {"kind": "sine", "terms": [{"amplitude": 1, "omega": w} for w in (1, 2, 3, 4)]}}}
    problems = unsupported(parse_scenario(data, base_dir=tmp_path))
    assert len(problems) == 2
    assert problems[0].startswith("reference.pitch: kind 'table'") and problems[1].startswith("disturbance.yaw: 4 sine")


def test_validates_and_refuses_bad_kind(fmus, signals_file):
    assert validate_fmu(str(fmus["HeliSignals"])) == []
    inst = signals_file.instantiate("bad")
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.fmu.setInteger(signals_file.vr(["phi_ref_kind"]), [2])
        inst.fmu.setReal(signals_file.vr(["phi_ref_rise_time"]), [0.0])
        inst.call("enterInitializationMode")
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        assert "phi_ref_rise_time" in inst.last_messages()
    finally:
        inst.free()
