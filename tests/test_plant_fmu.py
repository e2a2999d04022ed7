"""HeliPlant.fmu through real FMI calls (fmpy), against an independent
high-accuracy integration of eqs (1)-(2), plus its FMI glue contract."""

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

TABLE1 = dict(Jp=0.0215, Jy=0.0237, Ma=1.075, Dp=0.0071, Dy=0.022, la=0.002,
              Kpp=0.0011, Kpy=0.0021, Kyp=-0.0027, Kyy=0.0022, g=9.81)


def rhs(p, Vp, Vy, dp, dy):
    def f(t, x):
        th, ph, thd, phd = x
        s, c = math.sin(th), math.cos(th)
        mal2 = p["Ma"] * p["la"] ** 2
        thdd = (p["Kpp"] * Vp + p["Kpy"] * Vy - p["Ma"] * p["g"] * p["la"] * c - p["Dp"] * thd
                - mal2 * phd ** 2 * s * c) / (p["Jp"] + mal2) + dp
        phdd = (p["Kyp"] * Vp + p["Kyy"] * Vy - p["Dy"] * phd + 2 * mal2 * phd * thd * s * c) \
            / (p["Jy"] + mal2 * c * c) + dy
        return [thd, phd, thdd, phdd]
    return f


def start(plant_file, params=None, stop_time=None, name="plant"):
    inst = plant_file.instantiate(name)
    inst.call("setupExperiment", startTime=0.0, stopTime=stop_time)
    if params:
        inst.set(params)
    inst.call("enterInitializationMode")
    inst.call("exitInitializationMode")
    return inst


OUTPUTS = ["theta", "phi", "theta_dot", "phi_dot"]


def run_steps(inst, steps, inputs):
    fmu = inst.fmu
    vr_in = inst.file.vr(["Vp", "Vy", "d_pitch", "d_yaw"])
    vr_out = inst.file.vr(OUTPUTS)
    fmu.setReal(vr_in, inputs)
    t = 0.0
    traj = [fmu.getReal(vr_out)]
    times = [0.0]
    for k, h in enumerate(steps):
        fmu.doStep(t, h)
        t = sum(steps[:k + 1]) if len(steps) < 50 else (k + 1) * h
        traj.append(fmu.getReal(vr_out))
        times.append(t)
    return np.array(times), np.array(traj)


@pytest.mark.parametrize("inputs,initial,applied", [
    ((6.0, 7.0, 0.0, 0.0), dict(theta_0=0.1, phi_0=-0.2), (6.0, 7.0)),
    ((30.0, -40.0, 0.0, 0.0), dict(), (24.0, -24.0)),
    ((3.0, -2.0, 0.3, -0.2), dict(theta_dot_0=0.5, phi_dot_0=-1.0), (3.0, -2.0)),
], ids=["near hover", "clipped to 24 V", "disturbance + initial rates"])
def test_matches_independent_integration(plant_file, inputs, initial, applied):
    inst = start(plant_file, initial)
    try:
        times, traj = run_steps(inst, [1e-3] * 10000, list(inputs))
    finally:
        inst.free()
    x0 = [initial.get("theta_0", 0.0), initial.get("phi_0", 0.0),
          initial.get("theta_dot_0", 0.0), initial.get("phi_dot_0", 0.0)]
    sol = solve_ivp(rhs(TABLE1, applied[0], applied[1], inputs[2], inputs[3]), (0, 10), x0,
                    method="DOP853", rtol=1e-10, atol=1e-12, t_eval=times[::100], dense_output=False)
    assert sol.success
    assert_allclose(traj[::100, :2], sol.y[:2].T, rtol=0, atol=1e-6)
    assert_allclose(traj[::100, 2:], sol.y[2:].T, rtol=0, atol=1e-5)
    assert np.ptp(traj[:, 0]) > 0.01  # the plant actually moved


def test_variable_communication_steps(plant_file):
    steps = [1e-3, 3e-3, 0.5e-3, 7e-3, 2e-4, 0.05, 0.1]
    inst = start(plant_file, dict(theta_0=0.2))
    try:
        times, traj = run_steps(inst, steps, [5.0, 5.0, 0.1, 0.0])
    finally:
        inst.free()
    sol = solve_ivp(rhs(TABLE1, 5.0, 5.0, 0.1, 0.0), (0, times[-1]), [0.2, 0, 0, 0],
                    method="DOP853", rtol=1e-10, atol=1e-12, t_eval=times)
    assert_allclose(traj[:, :2], sol.y[:2].T, atol=1e-7)


def test_parameters_change_the_dynamics(plant_file):
    heavy = start(plant_file, dict(Ma=2.0, la=0.05))
    nominal = start(plant_file)
    try:
        _, a = run_steps(heavy, [1e-3] * 500, [0.0, 0.0, 0.0, 0.0])
        _, b = run_steps(nominal, [1e-3] * 500, [0.0, 0.0, 0.0, 0.0])
    finally:
        heavy.free()
        nominal.free()
    assert a[-1, 0] < b[-1, 0] - 0.1  # falls faster under a larger gravity torque


def test_refuses_a_step_past_stop_time(plant_file):
    inst = start(plant_file, stop_time=0.002)
    try:
        inst.fmu.doStep(0.0, 1e-3)
        inst.fmu.doStep(1e-3, 1e-3)
        with pytest.raises(FMICallException):
            inst.fmu.doStep(2e-3, 1e-3)
        assert "stop time" in inst.last_messages()
    finally:
        inst.free()


def test_call_sequence_and_argument_checks(plant_file):
    inst = plant_file.instantiate("seq")
    try:
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 1e-3)  # before initialization
        assert "illegal call sequence" in inst.last_messages()
        inst.call("setupExperiment", startTime=0.0)
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
        with pytest.raises(FMICallException):
            inst.fmu.setReal(inst.file.vr(["theta"]), [1.0])  # an output
        with pytest.raises(FMICallException):
            inst.fmu.setReal(inst.file.vr(["Jp"]), [1.0])  # fixed after init
        with pytest.raises(FMICallException):
            inst.fmu.setReal(inst.file.vr(["Vp"]), [float("nan")])
        assert "not finite" in inst.last_messages()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.5, 1e-3)  # wrong communication point
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, -1e-3)
        inst.fmu.doStep(0.0, 1e-3)  # still usable after refused calls
    finally:
        inst.free()


@pytest.mark.parametrize("name,value", [("Jp", -1.0), ("V_max", 0.0), ("max_internal_step", 0.0),
                                        ("Dy", float("inf"))], ids=["Jp<0", "V_max=0", "step=0", "Dy=inf"])
def test_bad_parameter_is_an_error_naming_it(plant_file, name, value):
    inst = plant_file.instantiate("bad")
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.set({name: value})
        inst.call("enterInitializationMode")
        with pytest.raises(FMICallException) as info:
            inst.fmu.exitInitializationMode()
        assert info.value.status == 3  # fmi2Error, not fatal
        assert name in inst.last_messages()
    finally:
        inst.free()


def test_reset_state_and_two_instances(plant_file):
    a = start(plant_file, dict(theta_0=0.3), name="a")
    b = start(plant_file, dict(theta_0=-0.3, Ma=1.5), name="b")
    try:
        _, first = run_steps(a, [1e-3] * 300, [4.0, 2.0, 0.0, 0.0])
        # Interleaving with another instance changes nothing.
        _, other = run_steps(b, [1e-3] * 300, [1.0, 1.0, 0.0, 0.0])
        a.fmu.reset()
        a.call("setupExperiment", startTime=0.0)
        a.set(dict(theta_0=0.3))
        a.call("enterInitializationMode")
        a.call("exitInitializationMode")
        _, again = run_steps(a, [1e-3] * 300, [4.0, 2.0, 0.0, 0.0])
        assert np.array_equal(first, again)
        assert not np.allclose(first, other)

        # State: save at 0.3 s, run on, restore, run again: bit-identical.
        vr_out = a.file.vr(OUTPUTS)
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)
        for k in range(300, 400):
            a.fmu.doStep(k * 1e-3, 1e-3)
        end = a.fmu.getReal(vr_out)
        a.fmu.setFMUstate(state)
        for k in range(300, 400):
            a.fmu.doStep(k * 1e-3, 1e-3)
        assert a.fmu.getReal(vr_out) == end
        restored = a.fmu.deSerializeFMUstate(blob)
        a.fmu.setFMUstate(restored)
        for k in range(300, 400):
            a.fmu.doStep(k * 1e-3, 1e-3)
        assert a.fmu.getReal(vr_out) == end
        a.fmu.freeFMUstate(state)
        a.fmu.freeFMUstate(restored)
    finally:
        a.free()
        b.free()


def test_many_instances_in_one_process(plant_file):
    for i in range(50):
        inst = start(plant_file, name=f"p{i}")
        inst.fmu.doStep(0.0, 1e-3)
        inst.free()


def sensor_run(plant_file, params, steps=2000, inputs=(5.5, 6.0, 0.0, 0.0)):
    inst = start(plant_file, params)
    try:
        fmu = inst.fmu
        fmu.setReal(inst.file.vr(["Vp", "Vy", "d_pitch", "d_yaw"]), list(inputs))
        names = ["theta", "phi", "theta_dot", "phi_dot", "theta_true", "phi_true", "theta_dot_true", "phi_dot_true"]
        vr = inst.file.vr(names)
        rows = []
        for k in range(steps):
            fmu.doStep(k * 1e-3, 1e-3)
            rows.append(fmu.getReal(vr))
    finally:
        inst.free()
    return np.array(rows)


def test_exact_sensors_by_default(plant_file):
    rows = sensor_run(plant_file, {})
    assert np.array_equal(rows[:, :4], rows[:, 4:])


def test_encoder_quantisation(plant_file):
    rows = sensor_run(plant_file, {"encoder_counts_pitch": 4096, "encoder_counts_yaw": 8192})
    for col, counts in ((0, 4096), (1, 8192)):
        q = 2 * np.pi / counts
        measured, true = rows[:, col], rows[:, col + 4]
        np.testing.assert_allclose(measured / q, np.round(measured / q), atol=1e-6)  # whole counts
        assert np.all(true - measured >= -1e-12) and np.all(true - measured < q)  # floored
    np.testing.assert_array_equal(rows[:, 2:4], rows[:, 6:8])  # rates untouched


def test_noise_is_gaussian_seeded_and_reproducible(plant_file):
    params = {"noise_std": 1e-3, "noise_seed": 42}
    a = sensor_run(plant_file, params, steps=5000)
    b = sensor_run(plant_file, params, steps=5000)
    c = sensor_run(plant_file, {**params, "noise_seed": 43}, steps=5000)
    assert np.array_equal(a, b) and not np.array_equal(a[:, 0], c[:, 0])
    noise = a[:, 0] - a[:, 4]
    assert abs(np.std(noise) - 1e-3) < 0.05e-3 and abs(np.mean(noise)) < 0.1e-3
    assert abs(np.corrcoef(noise[:-1], noise[1:])[0, 1]) < 0.05  # white
    np.testing.assert_array_equal(a[:, 4:], sensor_run(plant_file, {}, steps=5000)[:, 4:])  # physics unchanged


def test_rate_filter_differentiates_the_measured_angles(plant_file):
    wc = 100.0
    rows = sensor_run(plant_file, {"encoder_counts_pitch": 4096, "rate_filter_cutoff": wc}, steps=3000)
    theta_m, rate = rows[:, 0], rows[:, 2]
    # backward-Euler filtered derivative, recomputed from the outputs
    expected = np.empty_like(rate)
    prev_rate, prev_theta = 0.0, 0.0  # the plant starts at rest at theta = 0
    for k in range(len(rate)):
        prev_rate = (prev_rate + wc * (theta_m[k] - prev_theta)) / (1 + wc * 1e-3)
        prev_theta = theta_m[k]
        expected[k] = prev_rate
    np.testing.assert_allclose(rate, expected, rtol=1e-9, atol=1e-12)
    # After its transient the filter follows the true rate on average; each encoder
    # count it crosses adds a spike of wc q / (1 + wc h), about 0.14 rad/s here.
    late = slice(1000, None)
    err = rate[late] - rows[late, 6]
    assert abs(np.mean(err)) < 0.01 and np.max(np.abs(err)) < 0.2


# -- the rig's extras: thrust lag and pitch stops -----------------------------------------------
# A plant reduced to a double integrator on pitch (no gravity arm, no friction, no
# coupling): theta'' = Kpp V_eff / Jp, which has closed forms.
BARE = dict(Ma=0.0, la=0.0, Dp=0.0, Dy=0.0, Kpy=0.0, Kyp=0.0)


def test_thrust_lag_matches_the_first_order_closed_form(plant_file):
    tau, volts = 0.05, 10.0
    inst = start(plant_file, {**BARE, "thrust_time_constant": tau})
    try:
        times, traj = run_steps(inst, [1e-3] * 500, [volts, 0.0, 0.0, 0.0])
    finally:
        inst.free()
    gain = TABLE1["Kpp"] / TABLE1["Jp"] * volts
    t = times
    rate = gain * (t - tau * (1 - np.exp(-t / tau)))  # V_eff = V (1 - exp(-t / tau)), from rest
    angle = gain * (t ** 2 / 2 - tau * t + tau ** 2 * (1 - np.exp(-t / tau)))
    assert_allclose(traj[:, 2], rate, rtol=0, atol=1e-9)
    assert_allclose(traj[:, 0], angle, rtol=0, atol=1e-10)
    # without the lag the same plant has the full torque at once
    inst = start(plant_file, BARE)
    try:
        _, direct = run_steps(inst, [1e-3] * 500, [volts, 0.0, 0.0, 0.0])
    finally:
        inst.free()
    assert_allclose(direct[:, 2], gain * t, rtol=0, atol=1e-9)


def test_pitch_stops_hold_the_angle_and_zero_the_rate(plant_file):
    inst = start(plant_file, {**BARE, "pitch_stops": 1, "pitch_min": -0.2, "pitch_max": 0.3})
    try:
        times, up = run_steps(inst, [1e-3] * 2000, [20.0, 0.0, 0.0, 0.0])  # full thrust up
    finally:
        inst.free()
    gain = TABLE1["Kpp"] / TABLE1["Jp"] * 20.0
    impact = math.sqrt(2 * 0.3 / gain)  # theta = gain t^2 / 2 reaches the stop
    before = times < impact - 2e-3
    assert_allclose(up[before, 0], gain * times[before] ** 2 / 2, rtol=0, atol=1e-10)  # free flight until then
    after = times > impact + 2e-3
    assert np.all(up[after, 0] == 0.3) and np.all(up[after, 2] == 0.0) and up[:, 0].max() == 0.3
    inst = start(plant_file, {**BARE, "pitch_stops": 1, "pitch_min": -0.2, "pitch_max": 0.3})
    try:
        _, down = run_steps(inst, [1e-3] * 2000, [-20.0, 0.0, 0.0, 0.0])
    finally:
        inst.free()
    assert down[:, 0].min() == -0.2 and down[-1, 2] == 0.0


@pytest.mark.parametrize("params,expect", [
    ({"thrust_time_constant": -1.0}, "thrust_time_constant"),
    ({"pitch_stops": 1, "pitch_min": 0.5, "pitch_max": 0.1}, "pitch_min"),
    ({"pitch_stops": 1, "theta_0": 1.0}, "theta_0"),
], ids=["negative lag", "crossed stops", "start outside"])
def test_rig_parameters_are_checked_at_initialisation(plant_file, params, expect):
    inst = plant_file.instantiate("bad")
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.set(params)
        inst.call("enterInitializationMode")
        with pytest.raises(Exception) as info:
            inst.call("exitInitializationMode")
        assert expect in str(info.value)
    finally:
        inst.free()
