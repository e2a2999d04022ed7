"""Closed-loop co-simulation of both FMUs through the fmpy master; on the
FMI 3.0 twins, the same loop, sinks, metrics and verdict, and the same bytes
as the FMI 2.0 run, one version per master; FMU state through the master's
own instances on either version.

The twins run the same code, and the FMI layer passes doubles through
unchanged (test_fmi3.py), so every comparison of the versions is exact
equality.  (The bench, bench/bench_fmi3.py and bench/run_all.py, times the
two.)  Choosing the version (the scenario key, --fmi, sweeps and tunes on
either set) is in test_fmi_version.py."""

import json
from ctypes import c_double, c_uint

import numpy as np
import pytest

from heli_cosim.errors import FmuLoadError, InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.fmuset import FmuSet
from heli_cosim.master import COLUMNS, Master, RunStatus
from heli_cosim.metrics import compute_metrics
from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS
from heli_cosim.results import run_to_folder
from heli_cosim.scenario import derive, load_scenario, on_fmi_version, parse_scenario
from heli_cosim.signals import stack

from helpers import SCENARIOS, case2_cut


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
    """With the master's own checks bypassed (its range check and the law's
    problems(), as another tool would), the controller FMU itself refuses
    nn_nodes = 0 at its first step (fmi2Discard): the run ends incomplete with
    the FMU, the FMI function and its message."""
    import heli_cosim.master as master_module
    monkeypatch.setattr(master_module, "check_overrides", lambda *args: None)
    monkeypatch.setattr(master_module, "controller_problems", lambda *args: [])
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


def _short(**sim):
    return {"simulation": {"stop_time": 1.0, "step_size": 0.001, "output_interval": 0.01, **sim}}


def test_the_recorded_rows_hold_what_each_fmu_was_given(controller_file, plant_file):
    """Every reference input (value, rate, acceleration, per axis) and each disturbance lands in
    its own column: the signals differ on every channel, so a reordering shows."""
    import math
    data = dict(_short(), reference={
        "pitch": {"kind": "sine", "amplitude": 0.1, "omega": 1.3, "phase": 0.2},
        "yaw": {"kind": "sine", "amplitude": 0.25, "omega": 0.7, "phase": 1.1}},
        disturbance={"pitch": {"kind": "constant", "value": -0.3}, "yaw": {"kind": "constant", "value": 0.05}})
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(data))
    t = r.data["time"]
    for name, (a, w, ph) in {"theta": (0.1, 1.3, 0.2), "phi": (0.25, 0.7, 1.1)}.items():
        np.testing.assert_allclose(r.data[f"{name}_ref"], a * np.sin(w * t + ph), rtol=0, atol=1e-15)
        np.testing.assert_allclose(r.data[f"{name}_ref_dot"], a * w * np.cos(w * t + ph), rtol=0, atol=1e-15)
        np.testing.assert_allclose(r.data[f"{name}_ref_ddot"], -a * w * w * np.sin(w * t + ph), rtol=0, atol=1e-15)
    assert np.all(r.data["d_pitch"] == -0.3) and np.all(r.data["d_yaw"] == 0.05)
    # the controller's error outputs are what it was given, angle minus reference, per axis
    np.testing.assert_allclose(r.data["e_pitch"], r.data["theta"] - r.data["theta_ref"], atol=1e-15)
    np.testing.assert_allclose(r.data["e_yaw"], r.data["phi"] - r.data["phi_ref"], atol=1e-15)
    assert math.isclose(t[1] - t[0], 0.01) and len(t) == 100


def test_a_run_that_starts_later_keeps_its_time_base(controller_file, plant_file, monkeypatch):
    """start_time = 2 s: rows from 2 s, the experiment's stop time at 2 s + n h (a plant asked to
    stop earlier would refuse the steps), and an FMI error reports the time it happened."""
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(_short(start_time=2.0, stop_time=2.5, settle_time=2.2)))
        assert r.complete and r.steps_done == 500 and r.data["time"][0] == 2.0 and r.data["time"][-1] == 2.49
        import heli_cosim.master as master_module
        monkeypatch.setattr(master_module, "check_overrides", lambda *args: None)
        monkeypatch.setattr(master_module, "controller_problems", lambda *args: [])
        bad = m.run(parse_scenario(dict(_short(start_time=2.0, stop_time=2.5, settle_time=2.2),
                                        controller={"nn_nodes": 0})))
    assert bad.status is RunStatus.FMI_ERROR and " at t = 2 s" in bad.error


def test_run_checks_the_overrides_unless_the_caller_just_did(controller_file, plant_file):
    from heli_cosim.errors import CosimError, InputError
    scenario = parse_scenario(dict(_short(), plant={"Jp": -1.0}))
    with Master(controller_file, plant_file) as m:
        with pytest.raises(InputError, match="plant.Jp"):
            m.run(scenario)
        assert m.controller is None  # refused before any FMU call
        with pytest.raises(CosimError, match="Jp"):  # told it was checked: the plant itself refuses it
            m.run(scenario, checked=True)


def test_a_run_measures_its_own_wall_time(controller_file, plant_file):
    import time
    with Master(controller_file, plant_file) as m:
        started = time.perf_counter()
        r = m.run(parse_scenario(_short()))
        total = time.perf_counter() - started
    assert 0.0 < r.wall_time <= total


def test_an_instance_that_cannot_be_reset_is_made_again_from_its_own_file(controller_file, plant_file):
    """A fatal instance cannot be reset: it is freed and the same FMU instantiated afresh (the
    controller from the controller's file, the plant from the plant's), and the run is the same."""
    from heli_cosim.errors import CosimError
    scenario = parse_scenario(_short())
    with Master(controller_file, plant_file) as m:
        first = m.run(scenario)
        for inst in (m.controller, m.plant):
            def refuse():
                raise CosimError("cannot be reset")
            inst.reset = refuse
        again = m.run(scenario)
        assert m.controller.file is controller_file and m.plant.file is plant_file
    assert first.data.tobytes() == again.data.tobytes()


@pytest.mark.parametrize("which,name", [("controller", "S_max"), ("controller", "e_yaw"), ("controller", "phi_ref"),
                                        ("plant", "d_yaw"), ("plant", "phi_dot")],
                         ids=["controller S_max", "controller output", "controller input", "plant input",
                              "plant output"])
def test_an_fmu_without_a_variable_of_the_interface_is_refused(fmus, tmp_path, which, name):
    import zipfile
    from heli_cosim.errors import FmuLoadError
    from heli_cosim.fmu import FmuFile
    source = fmus["HeliController" if which == "controller" else "HeliPlant"]
    target = tmp_path / source.name
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(f'name="{name}"'.encode(), f'name="{name}_renamed"'.encode())
            zout.writestr(info, data)
    files = {"controller": fmus["HeliController"], "plant": fmus["HeliPlant"], which: target}
    with FmuFile(files["controller"]) as c, FmuFile(files["plant"]) as p:
        with pytest.raises(FmuLoadError, match=f"no variable {name}"):
            Master(c, p)


def _inject(monkeypatch, who, call, status, on, every_step=True):
    """The ``on``-th call of kind ``call`` (0 set, 1 doStep, 2 get) to ``who`` returns ``status``."""
    from heli_cosim.fmu import FastCalls, FmuInstance
    original = FmuInstance.fast_calls

    def injected(self):
        calls = original(self)
        if self.name != who:
            return calls
        fns, count = list(calls[:3]), [0]
        real = fns[call]

        def once(*args):
            count[0] += 1
            result = real(*args)
            return status if count[0] == on else result
        fns[call] = once
        return FastCalls(*fns, names=calls.names)
    monkeypatch.setattr(FmuInstance, "fast_calls", injected)


@pytest.mark.parametrize("call", [0, 1, 2], ids=["set", "doStep", "get"])
@pytest.mark.parametrize("who", ["controller", "plant"])
def test_a_failing_fmi_call_ends_the_run_naming_the_fmu_and_the_function(controller_file, plant_file, monkeypatch,
                                                                       who, call):
    """Any of the loop's six FMI calls returning an error status (here the 7th call of one kind)
    stops the run between steps, the rows so far kept, the message naming the FMU, the function
    and the time of the step."""
    _inject(monkeypatch, who, call, 3, 7)
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(_short(output_interval=0.001)))
    name = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")[call]
    # the plant's first get reads x(t0) before any step: its 7th get ends step 6, the others step 7
    step = 5 if (who, call) == ("plant", 2) else 6
    assert r.status is RunStatus.FMI_ERROR and r.steps_done == step
    assert r.error.startswith(f"{who}: {name} failed with status 3 (error) at t = {step * 0.001:g} s"), r.error
    assert len(r.data) == step + (who == "plant")  # the rows up to the failing call


@pytest.mark.parametrize("who,call,on,interval", [("plant", 2, 1, 0.001), ("controller", 2, 3, 0.01)],
                         ids=["plant's initial get", "controller's get between recorded rows"])
def test_the_calls_outside_the_recorded_steps_are_checked_too(controller_file, plant_file, monkeypatch, who, call,
                                                            on, interval):
    _inject(monkeypatch, who, call, 3, on)
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(_short(output_interval=interval)))
    assert r.status is RunStatus.FMI_ERROR and r.error.startswith(f"{who}: fmi2GetReal failed with status 3")


@pytest.mark.parametrize("call", [0, 1, 2], ids=["set", "doStep", "get"])
@pytest.mark.parametrize("who", ["controller", "plant"])
def test_a_warning_is_not_a_failure(controller_file, plant_file, monkeypatch, who, call):
    """fmi2Warning (1) from any call, on a recorded step and on one between two: the run goes on."""
    for on in (1, 2, 3, 8):
        _inject(monkeypatch, who, call, 1, on)
        with Master(controller_file, plant_file) as m:
            r = m.run(parse_scenario(_short(output_interval=0.002)))
        assert r.complete, (on, r.error)


def test_the_experiment_is_set_up_with_the_scenario_s_start_and_stop(controller_file, plant_file, monkeypatch):
    from heli_cosim.fmu import FmuInstance
    seen = []
    original = FmuInstance.setup_experiment
    monkeypatch.setattr(FmuInstance, "setup_experiment",
                        lambda self, start, stop: (seen.append((self.name, start, stop)), original(self, start, stop)))
    with Master(controller_file, plant_file) as m:
        m.run(parse_scenario(_short(start_time=2.0, stop_time=2.5, settle_time=2.2)))
    assert sorted(seen) == [("controller", 2.0, 2.5), ("plant", 2.0, 2.5)]


@pytest.mark.parametrize("plant", [{"theta_0": 0.5}, {"theta_0": -0.5}, {"phi_0": 0.5}, {"phi_0": -0.5}],
                         ids=["theta at +limit", "theta at -limit", "phi at +limit", "phi at -limit"])
def test_an_angle_exactly_at_the_limit_is_inside(controller_file, plant_file, plant):
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(dict(_short(angle_limit=0.5, stop_time=0.01, settle_time=0.0), plant=plant)))
    assert r.steps_done > 0


def test_a_pitch_that_diverges_later_is_caught_with_its_time(controller_file, plant_file):
    """Pitch thrust reversed (Kpp, Kpy < 0), starting at 2 s: the guard catches theta alone, at the
    time of the state (start time included)."""
    data = dict(_short(start_time=2.0, stop_time=12.0, settle_time=3.0, angle_limit=1.0),
                reference={"pitch": {"kind": "constant", "value": 0.3}}, plant={"Kpp": -0.0011, "Kpy": -0.0021})
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(data))
    t_div = float(r.error.rsplit("t = ", 1)[1].split(" s")[0])
    assert r.status is RunStatus.DIVERGED and 2.0 < t_div == pytest.approx(2.0 + r.steps_done * 0.001)
    assert np.abs(r.data["phi"]).max() < 1.0 and r.data["time"][-1] < t_div
    assert np.abs(r.data["theta"]).max() <= 1.0 and abs(r.data["theta"][-1]) > 0.8  # theta is the one that crossed


def test_jacobi_coupling_gives_the_plant_the_previous_step_s_voltage(controller_file, plant_file):
    """Jacobi: the plant integrates [t_n, t_n + h] with u_(n-1), the first step with u = 0; Gauss-Seidel
    with u_n.  One plant stepped by hand with the recorded voltages shows which one the master used."""
    from heli_cosim.fmu import FmuFile
    results = {}
    with Master(controller_file, plant_file) as m:
        for coupling in ("gauss-seidel", "jacobi"):
            results[coupling] = m.run(parse_scenario(_short(stop_time=0.02, output_interval=0.001,
                                                            coupling=coupling)))
    for coupling, delay in (("gauss-seidel", 0), ("jacobi", 1)):
        d = results[coupling].data
        inst = plant_file.instantiate("by hand")
        try:
            inst.setup_experiment(0.0, 0.02)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
            theta = []
            for n in range(len(d) - 1):
                vp = d["Vp"][n - delay] if n >= delay else 0.0
                vy = d["Vy"][n - delay] if n >= delay else 0.0
                inst.set({"Vp": vp, "Vy": vy, "d_pitch": d["d_pitch"][n], "d_yaw": d["d_yaw"][n]})
                inst.call("doStep", currentCommunicationPoint=n * 0.001, communicationStepSize=0.001)
                theta.append(inst.get_real(["theta"])[0])
        finally:
            inst.free()
        assert theta == list(d["theta"][1:]), coupling
    assert results["jacobi"].data["theta"].tobytes() != results["gauss-seidel"].data["theta"].tobytes()


def test_an_initial_state_beyond_the_guard_diverges_at_once(controller_file, plant_file):
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(dict(_short(angle_limit=0.5), plant={"phi_0": 0.6})))
        below = m.run(parse_scenario(dict(_short(angle_limit=0.5), plant={"theta_0": -0.6})))
    assert r.status is RunStatus.DIVERGED and r.steps_done == 0 and r.error.endswith("at t = 0 s")
    assert below.status is RunStatus.DIVERGED and below.steps_done == 0


def test_a_signal_stops_the_loop_between_two_steps(controller_file, plant_file):
    """A termination signal while the loop runs is recorded, the loop stops after the step in
    progress, and the result says which signal and when; progress reports (done, total)."""
    import os
    import signal
    seen = []

    def progress(done, total):
        seen.append((done, total))
        if done >= 8192:
            os.kill(os.getpid(), signal.SIGTERM)
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(_short(stop_time=20.0, settle_time=1.0)), progress=progress)
        whole = m.run(parse_scenario(_short(stop_time=9.0, settle_time=1.0)), progress=lambda d, t: seen.append((d, t)))
    assert r.status is RunStatus.INTERRUPTED and r.signal == signal.SIGTERM and not r.complete
    assert r.steps_done == 8193 and "interrupted by SIGTERM at t = 8.193 s" in r.error
    assert len(r.data) == 820 and r.data["time"][-1] == pytest.approx(8.19)
    assert seen[0] == (8192, 20000) and seen[-1] == (9000, 9000) and whole.complete and whole.signal is None


def test_long_runs_cross_the_signal_and_row_chunks_without_a_seam(controller_file, plant_file):
    """More steps than one chunk of evaluated signals (8192) and more rows than one chunk handed to
    the sink (4096): every row in order, none lost or repeated, the references exact throughout."""
    with Master(controller_file, plant_file) as m:
        r = m.run(parse_scenario(dict(_short(stop_time=10.0, settle_time=1.0, output_interval=0.001),
                                      reference={"pitch": {"kind": "sine", "amplitude": 0.1, "omega": 2.0}})))
    t = r.data["time"]
    assert len(t) == 10000 and np.array_equal(t, np.arange(10000) * 0.001)
    np.testing.assert_allclose(r.data["theta_ref"], 0.1 * np.sin(2.0 * t), rtol=0, atol=1e-15)
    assert np.all(np.diff(r.data["theta"][4090:4100]) != 0)  # a real trajectory across the row seam


# -- the FMI 3.0 twins: the FMI 2.0 run's bytes, one version per master ----------------------------------
@pytest.mark.parametrize("case", ["paper_case1", "paper_case2"])
def test_a_paper_case_on_the_fmi3_twins_writes_the_bytes_of_the_fmi2_run(fmus, fmus3, tmp_path, case):
    """The whole of ``heli-cosim run`` below the CLI (master, CSV sink,
    metrics, verdict, summary) on each set: results.csv byte for byte, the
    same metrics and verdict, and summary.json saying which version ran."""
    records, summaries = {}, {}
    for v, paths in ((2, fmus), (3, fmus3)):
        scenario = on_fmi_version(load_scenario(SCENARIOS / f"{case}.toml"), v)
        with FmuSet(paths, v) as s:
            records[v] = run_to_folder(s, scenario, tmp_path / str(v), plot=False)
        summaries[v] = json.loads((tmp_path / str(v) / "summary.json").read_text())
    csv2, csv3 = ((tmp_path / str(v) / "results.csv").read_bytes() for v in (2, 3))
    assert records[2].result.complete and records[3].result.complete
    assert csv2.count(b"\n") == 4001 and csv3 == csv2  # 40 s every 10 ms, and a header
    assert records[3].metrics == records[2].metrics and records[3].verdict.as_dict() == records[2].verdict.as_dict()
    for v in (2, 3):
        assert summaries[v]["fmi_version"] == v
        assert {f["fmiVersion"] for f in summaries[v]["fmus"].values()} == {f"{v}.0"}
        assert all(("/fmi3/" in f["path"]) == (v == 3) for f in summaries[v]["fmus"].values())
    assert summaries[3]["metrics"] == summaries[2]["metrics"]


def test_the_master_runs_one_version_and_says_so(fmus, fmus3):
    with FmuFile(fmus["HeliController"], fmi_version=2) as c2, FmuFile(fmus3["HeliPlant"], fmi_version=3) as p3:
        with pytest.raises(FmuLoadError) as info:
            Master(c2, p3)
    assert str(fmus["HeliController"]) in str(info.value) and str(fmus3["HeliPlant"]) in str(info.value)
    assert "FMI 2.0" in str(info.value) and "FMI 3.0" in str(info.value)
    scenario = parse_scenario(case2_cut(), "s.toml")
    assert scenario.fmi_version == 2
    with FmuSet(fmus3, 3) as s:
        master = s.master()
        assert master.fmi_version == 3
        with pytest.raises(InputError) as info:
            master.run(scenario)  # a scenario for FMI 2.0 on FMI 3.0 FMUs
        assert master.controller is None  # refused before any instance
    assert info.value.problems == [f"s.toml: simulation.fmi_version: the scenario runs on FMI 2.0, and "
                                   f"{fmus3['HeliController']} and {fmus3['HeliPlant']} are FMI 3.0 FMUs"]
    with FmuSet(fmus3, 2) as s, pytest.raises(FmuLoadError, match="an FMI 3.0 FMU where an FMI 2.0 FMU is expected"):
        s.file("HeliPlant")


# -- FMU state through the master's instances, on either version ----------------------------------------
class Stepper:
    """The master's Gauss-Seidel step, taken one at a time with the raw calls
    the master's loop uses (``fast_calls``) on the master's own instances.
    Each step returns the row the master records at that step (:data:`COLUMNS`)."""

    def __init__(self, ctrl, plant, scenario):
        self.calls = ctrl.fast_calls(), plant.fast_calls()
        cf, pf = ctrl.file, plant.file

        def vrs(file, names):
            return (c_uint * len(names))(*file.vr(names))
        self.c_in_vr, self.c_out_vr = vrs(cf, CONTROLLER_INPUTS), vrs(cf, CONTROLLER_OUTPUTS)
        self.p_in_vr, self.p_out_vr = vrs(pf, PLANT_INPUTS), vrs(pf, PLANT_OUTPUTS)
        self.c_in, self.c_out = (c_double * 10)(), (c_double * 10)()
        self.p_in, self.x = (c_double * 4)(), (c_double * 4)()
        self.h = scenario.step_size
        self.times = scenario.start_time + np.arange(scenario.n_steps) * self.h
        sc = scenario
        self.refs = stack([sc.references["pitch"], sc.references["yaw"]], self.times)[:, [0, 3, 1, 4, 2, 5]]
        self.dist = stack([sc.disturbances["pitch"], sc.disturbances["yaw"]], self.times)[:, [0, 3]]
        self.n = 0

    def step(self):
        (c_set, c_step, c_get, _), (p_set, p_step, p_get, _) = self.calls
        n, t = self.n, self.times[self.n]
        statuses = [p_get(self.p_out_vr, 4, self.x)]
        self.c_in[:] = list(self.x) + list(self.refs[n])
        statuses += [c_set(self.c_in_vr, 10, self.c_in), c_step(t, self.h, 1), c_get(self.c_out_vr, 10, self.c_out)]
        self.p_in[:] = [self.c_out[0], self.c_out[1], *self.dist[n]]
        statuses += [p_set(self.p_in_vr, 4, self.p_in), p_step(t, self.h, 1)]
        assert statuses == [0] * 6, statuses
        self.n += 1
        return [t, *self.c_in, *self.dist[n], *self.c_out]

    def run_to(self, n_end):
        return np.array([self.step() for _ in range(n_end - self.n)])


@pytest.mark.parametrize("version", (2, 3), ids=["fmi2", "fmi3"])
def test_state_round_trips_through_the_masters_instances_with_the_nn_weights(version_fmus, version):
    """Through the instances a master ran paper case 1 on (reset, initialised
    again by it): the steps equal the master's own run; the state taken at
    1 s, restored after running on to 3 s, and its serialized bytes restored
    likewise, give the same 2 s again bit for bit (the adapted NN weights are
    in it); the master's next run is unchanged by all this."""
    base = load_scenario(SCENARIOS / "paper_case1.toml")
    scenario = on_fmi_version(derive(base, simulation={"stop_time": 3.0, "settle_time": 1.0,
                                                       "output_interval": 1e-3}), version)
    with FmuSet(version_fmus, version) as s:
        master = s.master()
        reference = master.run(scenario).data
        plain = np.ascontiguousarray(reference).view(np.float64).reshape(len(reference), len(COLUMNS))
        ctrl, plant = master._initialise(scenario)  # what a run starts with: reset, set up, initialised
        assert ctrl.fmi_version == plant.fmi_version == version
        loop = Stepper(ctrl, plant, scenario)
        before = loop.run_to(1000)
        saved = [inst.get_state() for inst in (ctrl, plant)]
        blobs = [inst.serialize_state(st) for inst, st in zip((ctrl, plant), saved)]
        first = loop.run_to(3000)
        for inst, st in zip((ctrl, plant), saved):
            inst.set_state(st)
        loop.n = 1000
        again = loop.run_to(3000)
        for inst, blob in zip((ctrl, plant), blobs):
            restored = inst.deserialize_state(blob)
            inst.set_state(restored)
            inst.free_state(restored)
        loop.n = 1000
        from_bytes = loop.run_to(3000)
        for inst, st in zip((ctrl, plant), saved):
            inst.free_state(st)
        for inst in (ctrl, plant):
            inst.terminate()
        after = master.run(scenario).data
    assert np.array_equal(np.vstack([before, first]), plain)  # the stepper is the master's loop
    assert np.array_equal(first, again) and np.array_equal(first, from_bytes)
    assert after.tobytes() == reference.tobytes()
    weights = np.array(json.loads(blobs[0])["__law__"]["weights"])
    assert weights.shape == (32, 2) and np.abs(weights).max() > 0  # adapted weights, in the state
    nn = [COLUMNS.index("nn_pitch"), COLUMNS.index("nn_yaw")]
    assert np.abs(first[:, nn]).max() > 0 and np.ptp(first[:, COLUMNS.index("theta")]) > 0.01
