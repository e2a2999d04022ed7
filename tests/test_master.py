"""Closed-loop co-simulation of both FMUs through the fmpy master."""

import json

import numpy as np
import pytest

from heli_cosim.master import COLUMNS, Master, RunStatus
from heli_cosim.metrics import compute_metrics
from heli_cosim.scenario import load_scenario, parse_scenario

from helpers import SCENARIOS


def test_case2_bounded_and_respects_saturation(paper_runs):
    r = paper_runs["paper_case2"]
    d = r.data
    assert r.complete and r.error is None and r.steps_done == 40000
    assert len(d) == 4000 and d.dtype.names == COLUMNS
    np.testing.assert_allclose(d["time"], np.arange(4000) * 0.01, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(d.view(np.float64)))
    assert np.abs(d["Vp"]).max() <= 24.0 and np.abs(d["Vy"]).max() <= 24.0
    np.testing.assert_array_equal(d["Vp"], np.clip(d["u_pitch"], -24, 24))
    assert np.all(d["xi_hat_pitch"] == 0) and np.all(d["xi_hat_yaw"] == 0)  # observer off
    m = compute_metrics(d, 10.0)
    # Bounded tracking: errors stay within a few degrees after the transient.
    assert m["pitch"]["max_abs_error"] < np.radians(5) and m["yaw"]["max_abs_error"] < np.radians(5)
    # The references are followed: the error is small compared with the 10 / 25 deg amplitude.
    assert m["pitch"]["rms_error"] < 0.25 * np.radians(10) and m["yaw"]["rms_error"] < 0.1 * np.radians(25)


def test_case1_outcome_is_recorded(paper_runs, record_property):
    """Case 1 with the printed parameters: the outcome is recorded, whatever it
    is (the reproduction report examines it).  It runs to the end, stays finite,
    and the applied voltages respect S_max."""
    r = paper_runs["paper_case1"]
    d = r.data
    assert r.complete and len(d) == 4000
    assert np.all(np.isfinite(d.view(np.float64)))
    assert np.abs(d["Vp"]).max() <= 24.0 and np.abs(d["Vy"]).max() <= 24.0
    m = compute_metrics(d, 10.0)
    for axis in ("pitch", "yaw"):
        record_property(f"case1_{axis}_rms_error_deg", np.degrees(m[axis]["rms_error"]))
        record_property(f"case1_{axis}_peak_abs_u_V", m[axis]["peak_abs_u"])
    print("case 1 (printed parameters):", json.dumps(m))
    assert np.any(d["xi_hat_pitch"] != 0)  # the observer is active


def test_plant_mismatch_is_seen_by_the_observer(controller_file, plant_file):
    base = load_scenario(SCENARIOS / "paper_case1.toml").data
    data = json.loads(json.dumps(base))
    data["simulation"].update(stop_time=5.0, settle_time=2.0)
    data["controller"]["gamma"] = 0.01
    nominal = parse_scenario(data)
    data["plant"]["Ma"] = 1.3
    mismatched = parse_scenario(data)
    with Master(controller_file, plant_file) as m:
        a = m.run(nominal).data
        b = m.run(mismatched).data
    assert not np.allclose(a["xi_hat_pitch"], b["xi_hat_pitch"])
    assert np.max(np.abs(b["theta"] - a["theta"])) < np.radians(1)  # still tracking


def test_reruns_are_bit_identical(controller_file, plant_file):
    data = json.loads(json.dumps(load_scenario(SCENARIOS / "paper_case2.toml").data))
    data["simulation"].update(stop_time=3.0, settle_time=1.0)
    scenario = parse_scenario(data)
    with Master(controller_file, plant_file) as m:
        first = m.run(scenario).data
        second = m.run(scenario).data  # reused instances, fmi2Reset in between
    with Master(controller_file, plant_file) as m:
        third = m.run(scenario).data
    assert np.array_equal(first, second) and np.array_equal(first, third)


def test_output_interval_and_step(controller_file, plant_file):
    data = {"simulation": {"stop_time": 1.0, "step_size": 0.002, "output_interval": 0.1},
            "reference": {"pitch": {"kind": "constant", "value": 0.1}}}
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(data))
    assert r.complete and r.steps_done == 500
    np.testing.assert_allclose(r.data["time"], np.arange(10) * 0.1, atol=1e-12)
    assert np.all(r.data["theta_ref"] == 0.1)


def test_failure_mid_run_returns_partial_results(controller_file, plant_file):
    """A reversed yaw motor (a wiring fault) makes the loop diverge: the run stops
    at angle_limit with a clear message and keeps the rows before it."""
    data = {"simulation": {"stop_time": 20.0, "step_size": 0.001, "angle_limit": 3.0},
            "reference": {"yaw": {"kind": "constant", "value": 0.3}},
            "plant": {"Kyy": -0.0022, "Kyp": 0.0027}}
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(data))
        assert not r.complete
        assert r.status is RunStatus.DIVERGED and "angle_limit = 3 rad" in r.error
        assert 0 < r.steps_done < 20000 and len(r.data) >= 1
        # The guard checks every step: every recorded row is within the limit, and the
        # reported time is that of the first state beyond it, after the last row.
        t_div = float(r.error.rsplit("t = ", 1)[1].split(" s")[0])
        assert np.abs(r.data["phi"]).max() <= 3.0 and r.data["time"][-1] < t_div
        assert r.steps_done == round(t_div / 0.001)
        # The same master recovers for the next run.
        ok = m.run(parse_scenario({"simulation": {"stop_time": 0.1, "step_size": 0.001}}))
        assert ok.complete


def test_fmi_error_names_the_fmu_function_and_time(controller_file, plant_file, monkeypatch):
    """With the master's own range check bypassed (as another tool would), the
    controller FMU itself refuses nn_nodes = 0 at its first step (fmi2Discard):
    the run ends incomplete with the FMU, the FMI function and its message."""
    import heli_cosim.master as master_module
    monkeypatch.setattr(master_module, "check_overrides", lambda *args: None)
    scenario = parse_scenario({"simulation": {"stop_time": 0.5, "step_size": 0.001},
                               "controller": {"nn_nodes": 0}})
    with Master(controller_file, plant_file) as m:
        r = m.run(scenario)
    assert not r.complete and r.steps_done == 0 and len(r.data) == 0
    assert r.error.startswith("controller: fmi2DoStep failed with status 2 (discard) at t = 0 s")
    assert "nn_nodes" in r.error


def test_the_divergence_time_does_not_depend_on_the_output_interval(controller_file, plant_file):
    """The printed design with a tight guard: the same step ends the run whatever is recorded
    (the guard used to look at recorded rows only: 10 ms and 1 s gave different times)."""
    ends = set()
    with Master(controller_file, plant_file) as m:
        for interval in (0.001, 0.01, 0.5):
            data = {"simulation": {"stop_time": 20.0, "step_size": 0.001, "output_interval": interval,
                                   "angle_limit": 1.0},
                    "reference": {"pitch": {"kind": "sine", "amplitude": 0.17453292519943295, "omega": 1.0},
                                  "yaw": {"kind": "sine", "amplitude": 0.43633231299858238, "omega": 1.0}},
                    "disturbance": {"pitch": {"kind": "sine", "amplitude": -0.2, "omega": 1.0}},
                    "controller": {"k1_pitch": 15.0, "k1_yaw": 15.0, "k2_pitch": 20.0, "k2_yaw": 20.0,
                                   "Gamma_w": 15.0, "sigma_1": 0.1, "gamma": 0.1, "F_pitch": 15.0, "F_yaw": 15.0}}
            r = m.run(parse_scenario(data))
            assert r.status is RunStatus.DIVERGED, interval
            ends.add((r.steps_done, r.error))
    assert len(ends) == 1 and next(iter(ends))[0] % 500 != 0  # not a recorded step of the coarsest interval
