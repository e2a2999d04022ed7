"""HeliPlant.fmu through real FMI calls (fmpy), against an independent
high-accuracy integration of eqs (1)-(2), plus its FMI glue contract."""

import math
import os
from pathlib import Path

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


@pytest.mark.parametrize("tau", [1e-21, 1e-6, 1e-4, 2e-4])
def test_a_lag_far_below_the_substep_is_stable_and_next_to_none(plant_file, tau):
    """A lag shorter than the 0.25 ms substep (RK4 on the lag's own equation diverges below
    dt / 2.78, 90 us) stays finite, and the torque comes later by the lag, no more: the pitch
    rate (the voltage's integral here) falls behind the lag-free plant's by gain * tau."""
    volts = 10.0
    inst = start(plant_file, {**BARE, "thrust_time_constant": tau})
    try:
        _, lagged = run_steps(inst, [1e-3] * 200, [volts, 0.0, 0.0, 0.0])
    finally:
        inst.free()
    inst = start(plant_file, BARE)
    try:
        _, direct = run_steps(inst, [1e-3] * 200, [volts, 0.0, 0.0, 0.0])
    finally:
        inst.free()
    gain = TABLE1["Kpp"] / TABLE1["Jp"] * volts
    assert np.isfinite(lagged).all()
    behind = direct[:, 2] - lagged[:, 2]  # the rate lost to the lag [rad/s]: gain times the delay
    assert (behind >= -1e-15).all() and behind.max() <= gain * tau * (1 + 1e-9) + 1e-15
    assert behind[-1] == pytest.approx(gain * tau, rel=1e-9, abs=1e-15)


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


# -- the two axes differ in every parameter: a pitch/yaw swap anywhere changes the result --------------
ASYMMETRIC = dict(Jp=0.031, Jy=0.047, Ma=1.31, Dp=0.0093, Dy=0.041, la=0.05, Kpp=0.0023, Kpy=0.0009,
                  Kyp=-0.0014, Kyy=0.0031, g=9.78, V_max=15.0)  # la large: the coupling terms matter


def full_rhs(p, Vp, Vy, dp, dy, tau=0.0):
    """Eqs (1)-(2) with the amplifier clip and, for tau > 0, the first-order thrust lag of the clipped
    voltages (states 5, 6), written independently of the plant's C code."""
    clip = lambda v: max(-p["V_max"], min(p["V_max"], v))
    base = rhs(p, 0.0, 0.0, dp, dy)

    def f(t, x):
        vp, vy = (x[4], x[5]) if tau > 0 else (clip(Vp), clip(Vy))
        th, ph, thd, phd = x[:4]
        jp = p["Jp"] + p["Ma"] * p["la"] ** 2
        jy = p["Jy"] + p["Ma"] * p["la"] ** 2 * math.cos(th) ** 2
        d = base(t, x[:4])
        d[2] += (p["Kpp"] * vp + p["Kpy"] * vy) / jp
        d[3] += (p["Kyp"] * vp + p["Kyy"] * vy) / jy
        if tau > 0:
            d += [(clip(Vp) - x[4]) / tau, (clip(Vy) - x[5]) / tau]
        return d
    return f


def true_run(plant_file, params, inputs, steps, h=1e-3):
    inst = start(plant_file, params)
    try:
        fmu = inst.fmu
        fmu.setReal(inst.file.vr(["Vp", "Vy", "d_pitch", "d_yaw"]), list(inputs))
        vr = inst.file.vr(["theta_true", "phi_true", "theta_dot_true", "phi_dot_true"])
        rows = [fmu.getReal(vr)]
        for k in range(steps):
            fmu.doStep(k * h, h)
            rows.append(fmu.getReal(vr))
    finally:
        inst.free()
    return np.arange(steps + 1) * h, np.array(rows)


INITIAL = dict(theta_0=0.3, phi_0=-0.4, theta_dot_0=0.8, phi_dot_0=-1.7)


@pytest.mark.parametrize("inputs,rig", [
    ((11.0, -9.0, 0.21, -0.35), {}),
    ((20.0, -9.0, -0.1, 0.2), {}),
    ((-30.0, 40.0, 0.0, 0.0), {}),
    ((11.0, -9.0, 0.21, -0.35), {"pitch_stops": 1, "pitch_min": -5.0, "pitch_max": 5.0}),
    ((13.0, -25.0, 0.1, -0.2), {"thrust_time_constant": 0.03}),
], ids=["unclipped", "pitch clipped", "both clipped, reversed", "stops never reached", "thrust lag, yaw clipped"])
def test_asymmetric_plant_matches_independent_integration(plant_file, inputs, rig):
    tau = rig.get("thrust_time_constant", 0.0)
    times, traj = true_run(plant_file, {**ASYMMETRIC, **INITIAL, **rig}, inputs, 2000)
    x0 = [INITIAL["theta_0"], INITIAL["phi_0"], INITIAL["theta_dot_0"], INITIAL["phi_dot_0"]] + ([0.0, 0.0] if tau else [])
    sol = solve_ivp(full_rhs(ASYMMETRIC, *inputs, tau=tau), (0, times[-1]), x0, method="DOP853", rtol=1e-11,
                    atol=1e-12, t_eval=times[::50])
    assert sol.success
    assert_allclose(traj[::50, :2], sol.y[:2].T, rtol=0, atol=1e-8)
    assert_allclose(traj[::50, 2:4], sol.y[2:4].T, rtol=0, atol=1e-7)


def rk4(f, x, h, n):
    """n classical RK4 steps of h / n (the plant's integrator, written independently)."""
    x = np.array(x, dtype=float)
    dt = h / n
    for _ in range(n):
        k1 = np.array(f(0.0, x))
        k2 = np.array(f(0.0, x + 0.5 * dt * k1))
        k3 = np.array(f(0.0, x + 0.5 * dt * k2))
        k4 = np.array(f(0.0, x + dt * k3))
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def rk4_lagged(p, inputs, x, h, n, tau):
    """n RK4 steps of h / n on the four states, the thrust lag in closed form: the voltages that act at a
    stage's time s into a substep are V + (v - V) exp(-s / tau) of the clipped command V, the first
    stage's weight chosen so that RK4's (1, 4, 1) / 6 integrate the voltage exactly (written
    independently of the plant's C code); x holds the lagged voltages as states 5 and 6."""
    clip = lambda v: max(-p["V_max"], min(p["V_max"], v))
    V = np.array([clip(inputs[0]), clip(inputs[1])])
    x = np.array(x, dtype=float)
    dt = h / n
    for _ in range(n):
        v0 = x[4:].copy()

        first = 6 * tau / dt * (1 - math.exp(-dt / tau)) - 4 * math.exp(-dt / (2 * tau)) - math.exp(-dt / tau)

        def f(s, angles):
            vp, vy = V + (v0 - V) * (first if s == 0 else math.exp(-s / tau))
            return np.array(full_rhs(p, vp, vy, *inputs[2:])(0.0, list(angles))[:4])
        a = x[:4]
        k1 = f(0.0, a)
        k2 = f(dt / 2, a + 0.5 * dt * k1)
        k3 = f(dt / 2, a + 0.5 * dt * k2)
        k4 = f(dt, a + dt * k3)
        x[:4] = a + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[4:] = V + (v0 - V) * math.exp(-dt / tau)
    return x


@pytest.mark.parametrize("h,max_step,substeps,rig", [
    (0.1, 0.1, 1, {}), (0.1, 0.02, 5, {}), (0.05, 0.02, 3, {}), (0.06, 0.01, 6, {}), (0.27, 0.09, 3, {}),
    (0.05, 0.02, 3, {"thrust_time_constant": 0.07}), (0.06, 0.01, 6, {"pitch_stops": 1, "pitch_min": -3.0}),
], ids=["one substep", "five", "ceil(2.5) = 3", "h = 6 max exactly", "h / max = 3 + 4e-16", "lag: 3",
        "stops far away: 6"])
def test_each_step_is_the_fewest_equal_rk4_substeps(plant_file, h, max_step, substeps, rig):
    """Each communication step is ceil(h / max_internal_step) equal classical RK4 substeps (h an exact
    multiple does not round up), here long enough that another count or another RK4 weight shows."""
    tau = rig.get("thrust_time_constant", 0.0)
    params = {**ASYMMETRIC, **INITIAL, "max_internal_step": max_step, **rig}
    inputs = (11.0, -9.0, 0.21, -0.35)
    _, traj = true_run(plant_file, params, inputs, 3, h=h)
    x = [INITIAL["theta_0"], INITIAL["phi_0"], INITIAL["theta_dot_0"], INITIAL["phi_dot_0"]] + ([0.0, 0.0] if tau else [])
    f = full_rhs(ASYMMETRIC, *inputs, tau=tau)

    def step(x, n):
        return rk4_lagged(ASYMMETRIC, inputs, x, h, n, tau) if tau else rk4(f, x, h, n)
    for k in range(3):
        x = step(x, substeps)
        assert_allclose(traj[k + 1], x[:4], rtol=1e-12, atol=1e-14)
    wrong = step(x, substeps + 1)  # one substep more is visibly different at these steps
    assert np.abs(wrong[:4] - step(x, substeps)[:4]).max() > 1e-9


def test_gravity_acts_on_pitch_only_and_grows_with_the_arm(plant_file):
    """At rest, no input: pitch falls with Ma g la cos(theta) / (Jp + Ma la^2); yaw stays."""
    p = {**ASYMMETRIC, "theta_0": 0.5}
    times, traj = true_run(plant_file, p, [0.0, 0.0, 0.0, 0.0], 1)
    # after one 1 ms step from rest the rate is the acceleration times h (to O(h^2))
    acc = -p["Ma"] * p["g"] * p["la"] * math.cos(0.5) / (p["Jp"] + p["Ma"] * p["la"] ** 2)
    assert traj[1, 2] == pytest.approx(acc * 1e-3, rel=1e-3)
    assert traj[1, 1] == p.get("phi_0", 0.0) and traj[1, 3] == 0.0


# -- the sensor model -----------------------------------------------------------------------------
def test_encoders_floor_each_axis_with_its_own_counts(plant_file):
    """Different counts per axis, angles of both signs: measured = q floor(true / q), q = 2 pi / counts."""
    rows = sensor_run(plant_file, {"encoder_counts_pitch": 1000, "encoder_counts_yaw": 3000, "theta_0": -0.2,
                                   "phi_0": 0.1}, steps=1500, inputs=(20.0, 5.0, 0.0, 0.0))
    for col, counts in ((0, 1000), (1, 3000)):
        q = 2 * np.pi / counts
        measured, true = rows[:, col], rows[:, col + 4]
        assert_allclose(measured, q * np.floor(true / q), rtol=0, atol=1e-13)
        assert true.min() < 0 < true.max()  # both signs crossed: floor, not truncation towards zero
    assert len(np.unique(rows[:, 0])) > 5 and len(np.unique(rows[:, 1])) > 5


def test_one_count_per_revolution_is_still_an_encoder(plant_file):
    """counts = 1 (the smallest encoder) floors to whole turns; counts = 0 means exact."""
    rows = sensor_run(plant_file, {"encoder_counts_yaw": 1, "phi_0": 0.3}, steps=50, inputs=(0.0, 0.0, 0.0, 0.0))
    assert np.all(rows[:, 1] == 0.0) and np.all(rows[:, 5] > 0.29)
    assert np.array_equal(rows[:, 0], rows[:, 4])  # pitch stays exact


def test_the_first_measurement_is_quantised_without_noise(plant_file):
    inst = start(plant_file, {"encoder_counts_pitch": 1000, "encoder_counts_yaw": 3000, "noise_std": 0.01,
                              "theta_0": 0.1234, "phi_0": -0.4321, "theta_dot_0": 0.3, "phi_dot_0": -0.6,
                              "rate_filter_cutoff": 50.0})
    try:
        theta, phi, theta_dot, phi_dot = inst.get_real(OUTPUTS)
    finally:
        inst.free()
    q_p, q_y = 2 * np.pi / 1000, 2 * np.pi / 3000
    assert theta == pytest.approx(q_p * math.floor(0.1234 / q_p), abs=1e-15)
    assert phi == pytest.approx(q_y * math.floor(-0.4321 / q_y), abs=1e-15)
    assert (theta_dot, phi_dot) == (0.3, -0.6)  # the rate filter starts at the true rates


def test_noise_statistics_on_both_axes(plant_file):
    """Zero-mean Gaussian noise of the given standard deviation on each angle, white and independent
    between the axes; the rates are not noisy without the rate filter."""
    sigma = 2e-3
    rows = sensor_run(plant_file, {"noise_std": sigma, "noise_seed": 7}, steps=8000)
    for col in (0, 1):
        n = rows[:, col] - rows[:, col + 4]
        assert abs(np.std(n) / sigma - 1) < 0.04 and abs(np.mean(n)) < 0.05 * sigma
        kurtosis = np.mean((n - n.mean()) ** 4) / np.var(n) ** 2
        assert abs(kurtosis - 3.0) < 0.3  # Gaussian tails (a uniform has 1.8)
        assert np.mean(np.abs(n) > 2 * sigma) == pytest.approx(0.0455, abs=0.01)
        assert abs(np.corrcoef(n[:-1], n[1:])[0, 1]) < 0.05
    n_p, n_y = rows[:, 0] - rows[:, 4], rows[:, 1] - rows[:, 5]
    assert abs(np.corrcoef(n_p, n_y)[0, 1]) < 0.05
    np.testing.assert_array_equal(rows[:, 2:4], rows[:, 6:8])


@pytest.mark.parametrize("h,wc", [(1e-3, 60.0), (2.5e-3, 60.0), (1e-3, 0.8)], ids=["1 ms", "2.5 ms", "slow filter"])
def test_rate_filter_on_both_axes(plant_file, h, wc):
    """wc s / (s + wc) of the measured angles by backward Euler at the communication step, started at
    the true initial rates, on each axis with its own encoder; any cutoff > 0 filters."""
    params = {"encoder_counts_pitch": 2000, "encoder_counts_yaw": 5000, "rate_filter_cutoff": wc,
              "theta_0": 0.05, "phi_0": -0.1, "theta_dot_0": 0.4, "phi_dot_0": -0.9}
    inst = start(plant_file, params)
    try:
        fmu = inst.fmu
        fmu.setReal(inst.file.vr(["Vp", "Vy", "d_pitch", "d_yaw"]), [7.0, -5.0, 0.0, 0.0])
        vr = inst.file.vr(["theta", "phi", "theta_dot", "phi_dot", "theta_dot_true", "phi_dot_true"])
        rows = [fmu.getReal(vr)]
        for k in range(800):
            fmu.doStep(k * h, h)
            rows.append(fmu.getReal(vr))
    finally:
        inst.free()
    rows = np.array(rows)
    assert (rows[0, 2], rows[0, 3]) == (0.4, -0.9)
    for j in (0, 1):
        angle, rate = rows[:, j], rows[:, 2 + j]
        expected = [rate[0]]
        for k in range(1, len(rate)):
            expected.append((expected[-1] + wc * (angle[k] - angle[k - 1])) / (1 + wc * h))
        assert_allclose(rate, expected, rtol=1e-9, atol=1e-12)
        if wc > 10:
            assert abs(np.mean(rate[200:] - rows[200:, 4 + j])) < 0.02  # follows the true rate on average
        else:
            assert np.abs(rate[1:] - rows[1:, 4 + j]).max() > 0.1  # a slow filter lags visibly


# -- the thrust lag and the stops, per axis --------------------------------------------------------
def test_thrust_lag_on_both_axes_closed_form(plant_file):
    """Decoupled double integrators (BARE): each axis's rate is its gain times the lagged voltage's
    integral, with its own gain K / J and voltage; the yaw command is clipped first."""
    tau = 0.04
    p = {**BARE, "Jy": 0.05, "thrust_time_constant": tau}
    inst = start(plant_file, p)
    try:
        times, traj = run_steps(inst, [1e-3] * 400, [10.0, -30.0, 0.0, 0.0])
    finally:
        inst.free()
    t = times
    lagged_integral = t - tau * (1 - np.exp(-t / tau))
    assert_allclose(traj[:, 2], TABLE1["Kpp"] / TABLE1["Jp"] * 10.0 * lagged_integral, rtol=0, atol=1e-9)
    assert_allclose(traj[:, 3], TABLE1["Kyy"] / 0.05 * -24.0 * lagged_integral, rtol=0, atol=1e-9)


def test_stops_hold_against_gravity_and_release_inwards(plant_file):
    """Resting on the lower stop under gravity, the pitch stays there with zero rate; yaw is not stopped;
    thrust upwards lifts it off at once."""
    p = {**ASYMMETRIC, "la": 0.002, "pitch_stops": 1, "pitch_min": -0.2, "pitch_max": 0.6, "theta_0": -0.2,
         "phi_0": 0.1}  # a short arm: 15 V of pitch thrust can lift it
    inst = start(plant_file, p)
    try:
        times, rest = run_steps(inst, [1e-3] * 200, [0.0, 6.0, 0.0, 0.0])
        fmu = inst.fmu
        fmu.setReal(inst.file.vr(["Vp", "Vy"]), [15.0, 0.0])
        lifted = []
        for k in range(200, 400):
            fmu.doStep(k * 1e-3, 1e-3)
            lifted.append(fmu.getReal(inst.file.vr(OUTPUTS)))
    finally:
        inst.free()
    assert np.all(rest[:, 0] == -0.2) and np.all(rest[:, 2] == 0.0)
    assert rest[-1, 1] > 0.1 + 1e-4 and rest[-1, 3] > 0  # the yaw motor turns it freely
    lifted = np.array(lifted)
    assert np.all(lifted[:, 0] > -0.2) and np.all(np.diff(lifted[:, 0]) > 0) and lifted[-1, 0] < 0.6


# -- parameter checks at their boundaries -------------------------------------------------------------
REAL_PARAMETERS = ["Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy", "g", "V_max", "theta_0", "phi_0",
                   "theta_dot_0", "phi_dot_0", "max_internal_step", "noise_std", "rate_filter_cutoff",
                   "thrust_time_constant", "pitch_min", "pitch_max"]


def init_error(plant_file, params):
    """The message of a refused initialisation, or None when it is accepted."""
    inst = plant_file.instantiate("check")
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.set(params)
        inst.call("enterInitializationMode")
        try:
            inst.fmu.exitInitializationMode()
        except FMICallException as exc:
            assert exc.status == 3  # fmi2Error, not fatal
            return inst.last_messages()
        inst.fmu.doStep(0.0, 1e-3)
        return None
    finally:
        inst.free()


@pytest.mark.parametrize("name", REAL_PARAMETERS)
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
def test_every_real_parameter_must_be_finite(plant_file, name, value):
    message = init_error(plant_file, {name: value})
    assert message and name in message and "not finite" in message


@pytest.mark.parametrize("name", ["Jp", "Jy", "g", "V_max", "max_internal_step"])
@pytest.mark.parametrize("value", [0.0, -1e-3], ids=["0", "negative"])
def test_positive_parameters_at_their_boundary(plant_file, name, value):
    message = init_error(plant_file, {name: value})
    assert message and name in message and "> 0" in message
    assert init_error(plant_file, {name: 1e-4}) is None


@pytest.mark.parametrize("name", ["Ma", "Dp", "Dy", "la", "encoder_counts_pitch", "encoder_counts_yaw", "noise_std",
                                  "noise_seed", "rate_filter_cutoff", "thrust_time_constant"])
def test_nonnegative_parameters_at_their_boundary(plant_file, name):
    message = init_error(plant_file, {name: -1})
    assert message and name in message and ">= 0" in message
    assert init_error(plant_file, {name: 0}) is None


@pytest.mark.parametrize("params,expect", [
    ({"pitch_stops": 2}, "pitch_stops"), ({"pitch_stops": -1}, "pitch_stops"),
    ({"pitch_stops": 1, "pitch_min": 0.3, "pitch_max": 0.3}, "pitch_min"),
    ({"pitch_stops": 1, "theta_0": 0.6500001}, "theta_0"), ({"pitch_stops": 1, "theta_0": -0.6500001}, "theta_0"),
    ({"pitch_stops": 0, "pitch_min": 0.5, "pitch_max": 0.1, "theta_0": 2.0}, None),
    ({"pitch_stops": 1, "theta_0": 0.65}, None), ({"pitch_stops": 1, "theta_0": -0.65}, None),
    ({"pitch_stops": 1, "pitch_min": 0.2, "pitch_max": 0.2000001, "theta_0": 0.2}, None),
], ids=["stops 2", "stops -1", "equal stops", "above the upper stop", "below the lower stop",
        "stops off: not checked", "on the upper stop", "on the lower stop", "narrowest stops"])
def test_stop_parameters_at_their_boundaries(plant_file, params, expect):
    message = init_error(plant_file, params)
    if expect is None:
        assert message is None
    else:
        assert message and expect in message


def test_reset_restarts_the_lagged_motors_and_the_noise(plant_file):
    """After a run with the thrust lag and noise, fmi2Reset and a new initialisation give the first
    run again bit for bit: the motors start at rest again and the noise sequence restarts."""
    params = {**ASYMMETRIC, "thrust_time_constant": 0.05, "noise_std": 1e-3, "noise_seed": 3,
              "encoder_counts_pitch": 3000}
    inst = start(plant_file, params)
    try:
        _, first = run_steps(inst, [1e-3] * 300, [12.0, -8.0, 0.0, 0.0])
        inst.fmu.reset()
        inst.call("setupExperiment", startTime=0.0)
        inst.set(params)
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
        _, again = run_steps(inst, [1e-3] * 300, [12.0, -8.0, 0.0, 0.0])
    finally:
        inst.free()
    assert np.array_equal(first, again)
    assert np.abs(first[-1, 2:]).min() > 0  # both axes moved, so both lag states were charged


@pytest.mark.parametrize("params,text", [
    ({"Jy": -0.5}, "parameter Jy = -0.5 must be > 0"),
    ({"Dy": -0.25}, "parameter Dy = -0.25 must be >= 0"),
    ({"phi_0": float("inf")}, "parameter phi_0 = inf is not finite"),
    ({"pitch_stops": 1, "pitch_min": 0.4, "pitch_max": 0.3}, "parameter pitch_min = 0.4 must be below pitch_max = 0.3"),
    ({"pitch_stops": 1, "theta_0": 0.7, "phi_0": -0.1}, "parameter theta_0 = 0.7 lies outside the pitch stops [-0.65, 0.65]"),
], ids=["positive", "non-negative", "finite", "crossed stops", "outside the stops"])
def test_refusals_name_the_parameter_and_its_value(plant_file, params, text):
    assert text in init_error(plant_file, params)


def test_every_model_path_is_memory_safe(tmp_path):
    """The plant's sources with the FMI glue and a small driver (tests/native_host/plant_memcheck.c),
    built with AddressSanitizer and UBSan: every path of the model (plain RK4, lag, stops hit and left,
    sensors, reset, divergence) runs without an out-of-bounds access or undefined behaviour, which no
    comparison of outputs would see.  The diverging plants stop being stepped: refused, not non-finite."""
    import shutil
    import subprocess

    import fmpy

    from heli_cosim.build import SOURCE_ROOT, nominal_table1
    from heli_cosim.c_model import table1_header
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    glue = [SOURCE_ROOT / "c_common" / n for n in ("fmi2_glue.c", "glue_core.c", "glue_core.h", "model_api.h")]
    for src in list((SOURCE_ROOT / "plant" / "sources").iterdir()) + glue:
        shutil.copy2(src, tmp_path / src.name)
    (tmp_path / "table1.h").write_text(table1_header(nominal_table1()))
    driver = Path(__file__).parent / "native_host" / "plant_memcheck.c"
    exe = tmp_path / "plant_memcheck"
    build = subprocess.run([cc, "-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
                            "-fno-sanitize-recover=all", "-I", str(tmp_path), "-I", str(Path(fmpy.__file__).parent / "c-code"),
                            str(tmp_path / "heli_plant.c"), str(tmp_path / "fmi2_glue.c"), str(tmp_path / "glue_core.c"),
                            str(driver), "-lm", "-o", str(exe)],
                           capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        pytest.skip(f"the compiler cannot build with sanitizers: {build.stderr[:200]}")
    assert build.returncode == 0, build.stderr
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=23"
    proc = subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cases = dict(line.split(": ") for line in proc.stdout.splitlines())
    assert cases["plain"] == "300 steps, 0 non-finite outputs", cases
    assert cases["stops and lag"] == "400 steps, 0 non-finite outputs", cases
    assert all(text.endswith(" 0 non-finite outputs") for text in cases.values()), cases
    for case in ("diverging", "diverging rig"):
        assert int(cases[case].split()[0]) < 50, cases  # refused once the state stops being finite

