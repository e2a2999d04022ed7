"""The LQR + integral baseline: its design, its FMU, and a closed loop."""

import dataclasses
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.linalg import solve_continuous_are

from heli_cosim.fmu import FmuFile
from heli_cosim.master import Master
from heli_cosim.metrics import compute_metrics
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_lqri_law import BRYSON, LQRILaw, LQRIParameters, Nominal, care, design

from helpers import ROOT, SCENARIOS


def test_riccati_solution_matches_scipy():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(6, 6))
    b = rng.normal(size=(6, 2))
    q = np.diag(rng.uniform(1, 10, 6))
    r = np.diag([0.5, 2.0])
    np.testing.assert_allclose(care(a, b, q, r), solve_continuous_are(a, b, q, r), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("weights", [{}, BRYSON], ids=["tuned defaults", "Bryson"])
def test_design_stabilises_the_linearisation(weights):
    params = LQRIParameters(**weights)
    k = design(params)
    m = params.nominal
    mal2 = m.Ma * m.la ** 2
    a = np.zeros((6, 6))
    a[0, 2] = a[1, 3] = a[4, 0] = a[5, 1] = 1
    a[2, 2], a[3, 3] = -m.Dp / (m.Jp + mal2), -m.Dy / (m.Jy + mal2)
    b = np.zeros((6, 2))
    b[2:4] = [[m.Kpp / (m.Jp + mal2), m.Kpy / (m.Jp + mal2)], [m.Kyp / (m.Jy + mal2), m.Kyy / (m.Jy + mal2)]]
    assert np.max(np.linalg.eigvals(a - b @ k).real) < -0.1


def test_anti_windup_freezes_the_integrators():
    law = LQRILaw(LQRIParameters(**BRYSON))  # gentle weights: a small error does not saturate
    law.step(0.5, 0.5, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)  # a large error saturates both inputs
    assert law.integral == [0.0, 0.0]
    law.step(0.001, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)  # a small one integrates
    assert law.integral[0] == pytest.approx(1e-6)


# -- the design against an independent one, on a plant whose two axes differ everywhere --------------
ASYMMETRIC = Nominal(Jp=0.031, Jy=0.047, Ma=1.31, Dp=0.0093, Dy=0.041, la=0.0025, Kpp=0.0030, Kpy=0.0009,
                     Kyp=-0.0014, Kyy=0.0031, g=9.78)
WEIGHTS = dict(q_angle=3.0e3, q_rate=0.5, q_int=2.0e4, r=2.0e-3, S_max=24.0)  # gentle: small errors stay linear


def independent_linearisation(n):
    """Eqs (1)-(2) linearised at theta = 0, zero rates, written out by hand:
    (Jp + Ma la^2) theta'' = Kpp Vp + Kpy Vy - Dp theta' (gravity cancelled by the feed-forward),
    (Jy + Ma la^2) phi''   = Kyp Vp + Kyy Vy - Dy phi', with states
    [theta, phi, theta', phi', int theta, int phi]."""
    jp = n.Jp + n.Ma * n.la ** 2
    jy = n.Jy + n.Ma * n.la ** 2  # cos(0)^2 = 1
    a = np.array([[0, 0, 1, 0, 0, 0],
                  [0, 0, 0, 1, 0, 0],
                  [0, 0, -n.Dp / jp, 0, 0, 0],
                  [0, 0, 0, -n.Dy / jy, 0, 0],
                  [1, 0, 0, 0, 0, 0],
                  [0, 1, 0, 0, 0, 0]], dtype=float)
    b = np.array([[0, 0], [0, 0], [n.Kpp / jp, n.Kpy / jp], [n.Kyp / jy, n.Kyy / jy], [0, 0], [0, 0]])
    return a, b


@pytest.mark.parametrize("nominal,weights", [(ASYMMETRIC, WEIGHTS), (ASYMMETRIC, {}), (Nominal(), {})],
                         ids=["asymmetric plant", "asymmetric plant, tuned weights", "Table 1, tuned weights"])
def test_design_equals_an_independent_lqr(nominal, weights):
    params = LQRIParameters(nominal=nominal, **weights)
    a, b = independent_linearisation(nominal)
    q = np.diag([params.q_angle, params.q_angle, params.q_rate, params.q_rate, params.q_int, params.q_int])
    r = params.r * np.eye(2)
    x = solve_continuous_are(a, b, q, r)
    k = np.linalg.solve(r, b.T @ x)
    np.testing.assert_allclose(design(params), k, rtol=1e-6, atol=1e-9 * np.abs(k).max())
    np.testing.assert_allclose(LQRILaw(params).gain, k, rtol=1e-6, atol=1e-9 * np.abs(k).max())


def test_riccati_refuses_an_unstabilisable_pair():
    with pytest.raises(ValueError, match="stabilising"):
        care(np.array([[0.0]]), np.array([[0.0]]), np.array([[0.0]]), np.array([[1.0]]))  # a mode on the axis


def feed_forward(n, theta):
    """u_ff with P(theta) u_ff = [Ma g la cos(theta) / (Jp + Ma la^2), 0], solved by numpy."""
    jp = n.Jp + n.Ma * n.la ** 2
    jy = n.Jy + n.Ma * n.la ** 2 * np.cos(theta) ** 2
    p = np.array([[n.Kpp / jp, n.Kpy / jp], [n.Kyp / jy, n.Kyy / jy]])
    return np.linalg.solve(p, [n.Ma * n.g * n.la * np.cos(theta) / jp, 0.0])


@pytest.mark.parametrize("theta", [-0.6, 0.0, 0.35, 1.1])
def test_gravity_feed_forward_by_hand(theta):
    """At zero error (on the reference, at rest, integrators empty) the law applies the feed-forward alone."""
    law = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **WEIGHTS))
    out = law.step(theta, -0.4, 0.0, 0.0, theta, -0.4, 0.0, 0.0, 0.0, 0.0, 1e-3)
    uff = feed_forward(ASYMMETRIC, theta)
    np.testing.assert_allclose([out.u_pitch, out.u_yaw], uff, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([out.sat_u_pitch, out.sat_u_yaw], uff, rtol=1e-12, atol=1e-12)
    assert abs(uff[1]) > 0.1 * abs(uff[0])  # the cross-coupling needs a yaw voltage too
    assert out.e_pitch == 0.0 and out.e_yaw == 0.0 and law.integral == [0.0, 0.0]


@pytest.mark.parametrize("theta", [-0.3, 0.0, 0.5])
def test_state_feedback_and_integrators_by_hand(theta):
    """u = u_ff(theta) - K e with e = [theta - theta_d, phi - phi_d, theta' - theta_d', phi' - phi_d',
    int(theta - theta_d), int(phi - phi_d)]; the integrators add h e per sample (explicit Euler)."""
    law = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **WEIGHTS))
    k = law.gain
    h = 2e-3
    state = dict(theta=theta + 0.003, phi=0.2 - 0.001, theta_dot=0.02, phi_dot=-0.05)
    ref = dict(theta=theta, phi=0.2, theta_dot=0.011, phi_dot=-0.017, theta_ddot=3.0, phi_ddot=-5.0)
    integral = np.zeros(2)
    for _ in range(4):
        out = law.step(state["theta"], state["phi"], state["theta_dot"], state["phi_dot"], ref["theta"], ref["phi"],
                       ref["theta_dot"], ref["phi_dot"], ref["theta_ddot"], ref["phi_ddot"], h)
        e = np.array([0.003, -0.001, 0.02 - 0.011, -0.05 + 0.017, *integral])
        u = feed_forward(ASYMMETRIC, state["theta"]) - k @ e
        np.testing.assert_allclose([out.u_pitch, out.u_yaw], u, rtol=1e-9, atol=1e-9)
        assert max(abs(u)) < 24.0  # not saturated: the integrators run
        assert (out.e_pitch, out.e_yaw) == pytest.approx((0.003, -0.001), abs=1e-15)
        integral += h * e[:2]
        np.testing.assert_allclose(law.integral, integral, rtol=1e-12, atol=0)
    assert np.all(np.abs(k[:, 4:]) > 0) and integral[0] > 0 > integral[1]


@pytest.mark.parametrize("axis,error", [(0, (0.01, 0.0)), (1, (0.0, 0.02))], ids=["pitch saturates", "yaw saturates"])
def test_either_input_saturating_freezes_both_integrators(axis, error):
    args = [error[0], 0.2 + error[1], 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 1e-3]
    u = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **WEIGHTS)).step(*args)[2:4]
    assert abs(u[axis]) > abs(u[1 - axis])  # this state drives the chosen input hardest
    # S_max exactly at that input's |u|: it counts as saturated, and both integrators stop
    s = abs(u[axis])
    frozen = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **dict(WEIGHTS, S_max=s)))
    out = frozen.step(*args)
    assert frozen.integral == [0.0, 0.0]
    assert [out.sat_u_pitch, out.sat_u_yaw] == pytest.approx(list(u), rel=1e-15)
    free = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **dict(WEIGHTS, S_max=s * 1.000001)))
    free.step(*args)
    assert free.integral == pytest.approx([1e-3 * error[0], 1e-3 * error[1]], abs=1e-18)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_saturated_outputs_clip_each_axis(sign):
    law = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **dict(WEIGHTS, S_max=2.0)))
    out = law.step(sign * 0.5, -sign * 0.7, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)
    assert abs(out.u_pitch) > 2.0 and abs(out.u_yaw) > 2.0
    assert out.sat_u_pitch == math.copysign(2.0, out.u_pitch) and out.sat_u_yaw == math.copysign(2.0, out.u_yaw)
    assert law.integral == [0.0, 0.0]


def test_state_round_trip_and_reset():
    law = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **WEIGHTS))
    for k in range(5):
        law.step(0.002 * k, -0.001 * k, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)
    saved = law.get_state()
    assert saved["integral"] == law.integral and saved["integral"][0] > 0 > saved["integral"][1]
    tail = [law.step(0.01, 0.02, 0.1, -0.1, 0, 0, 0, 0, 0, 0, 1e-3) for _ in range(3)]
    other = LQRILaw(LQRIParameters(nominal=ASYMMETRIC, **WEIGHTS))
    other.set_state(saved)
    assert [other.step(0.01, 0.02, 0.1, -0.1, 0, 0, 0, 0, 0, 0, 1e-3) for _ in range(3)] == tail
    law.reset()
    assert law.integral == [0.0, 0.0]


def test_weights_are_the_documented_design():
    """The defaults are the best trial of lqri_rig.toml, the weights rounded to three digits and r (held
    fixed at 1/(24 V)^2 by the tuning) written with four (scenarios/tuning/README.md); BRYSON is
    Bryson's rule for 1 deg, 0.2 rad/s, 0.01 rad s and 24 V."""
    import csv
    rows = list(csv.DictReader((ROOT / "docs" / "tuning" / "lqri_rig" / "trials.csv").open()))
    best = min((r for r in rows if r["status"] == "ok"), key=lambda r: float(r["score"]))
    defaults = LQRIParameters()
    for name in ("q_angle", "q_rate", "q_int"):
        assert getattr(defaults, name) == float(f"{float(best[name]):.3g}"), name
    assert float(best["r"]) == pytest.approx(1 / 24 ** 2) and defaults.r == float(f"{1 / 24 ** 2:.4g}")
    assert defaults.S_max == 24.0 and defaults.nominal == Nominal()
    assert BRYSON == pytest.approx(dict(q_angle=1 / math.radians(1) ** 2, q_rate=1 / 0.2 ** 2, q_int=1 / 0.01 ** 2,
                                        r=1 / 24 ** 2), rel=1e-15)


# -- parameter checks at their boundaries ------------------------------------------------------------
BAD_VALUES = [0.0, -1.0, float("nan"), float("inf"), -float("inf")]


@pytest.mark.parametrize("name", ["q_angle", "q_rate", "q_int", "r", "S_max"])
@pytest.mark.parametrize("value", BAD_VALUES, ids=["0", "negative", "nan", "inf", "-inf"])
def test_weights_must_be_finite_and_positive(name, value):
    params = LQRIParameters(**{name: value})
    assert [p.split(" ")[0] for p in params.problems()] == [name]
    with pytest.raises(ValueError, match=name):
        LQRILaw(params)


@pytest.mark.parametrize("name", ["q_angle", "q_rate", "q_int", "r", "S_max"])
def test_smallest_positive_weight_is_valid(name):
    assert LQRIParameters(**{name: 1e-3}).problems() == []


@pytest.mark.parametrize("field_name", [f.name for f in dataclasses.fields(Nominal)])
@pytest.mark.parametrize("value", [float("nan"), float("inf")], ids=["nan", "inf"])
def test_nominal_values_must_be_finite(field_name, value):
    params = LQRIParameters(nominal=dataclasses.replace(Nominal(), **{field_name: value}))
    assert params.problems() == [f"{field_name}_nom must be a finite number, got {value!r}"]


@pytest.mark.parametrize("field_name", ["Jp", "Jy", "g"])
@pytest.mark.parametrize("value", [0.0, -0.01], ids=["0", "negative"])
def test_inertias_and_gravity_must_be_positive(field_name, value):
    params = LQRIParameters(nominal=dataclasses.replace(Nominal(), **{field_name: value}))
    assert params.problems() == ["Jp_nom, Jy_nom and g_nom must be > 0"]
    assert LQRIParameters(nominal=dataclasses.replace(Nominal(), **{field_name: 1e-3})).problems() == []


def test_singular_input_matrix_is_refused():
    """Kpp Kyy = Kpy Kyp: both motors push along one direction, the design cannot act on both axes."""
    singular = dataclasses.replace(Nominal(), Kpp=0.002, Kpy=0.001, Kyp=0.004, Kyy=0.002)
    problems = LQRIParameters(nominal=singular).problems()
    assert len(problems) == 1 and "singular" in problems[0]
    nearly = dataclasses.replace(singular, Kyy=0.0021)
    assert LQRIParameters(nominal=nearly).problems() == []


def test_several_problems_are_reported_together():
    params = LQRIParameters(q_angle=0.0, r=float("nan"), nominal=dataclasses.replace(Nominal(), Dy=float("inf")))
    assert [p.split(" ")[0] for p in params.problems()] == ["q_angle", "r", "Dy_nom"]


@pytest.mark.parametrize("value", [None, "1.0", [1.0]], ids=["None", "string", "list"])
def test_non_numbers_are_problems_not_exceptions(value):
    params = LQRIParameters(q_rate=value, nominal=dataclasses.replace(Nominal(), Kyp=value))
    assert [p.split(" ")[0] for p in params.problems()] == ["q_rate", "Kyp_nom"]


# -- the FMU and a closed loop through the master (built FMUs: kept last, the fast tests decide first) --
def test_fmu_interface_equals_the_controllers(fmus, controller_file):
    assert validate_fmu(str(fmus["HeliLQRI"])) == []
    with FmuFile(fmus["HeliLQRI"], "HeliLQRI") as lqri:
        for causality in ("input", "output"):
            assert lqri.names(causality) == controller_file.names(causality)
        assert lqri.variables["q_angle"].unit and float(lqri.variables["Jp_nom"].start) == 0.0215


def test_closed_loop_bounded_and_tracking(fmus, plant_file):
    scenario = load_scenario(SCENARIOS / "paper_case1.toml").data
    scenario = {**scenario, "controller_fmu": "HeliLQRI",
                "controller": {"S_max": 24.0}}  # the NN controller's keys do not apply
    with FmuFile(fmus["HeliLQRI"], "HeliLQRI") as lqri, Master(lqri, plant_file) as m:
        r = m.run(parse_scenario(scenario))
    d = r.data
    assert r.complete and np.all(np.isfinite(d.view(np.float64)))
    assert np.abs(d["Vp"]).max() <= 24.0 and np.abs(d["Vy"]).max() <= 24.0
    assert np.all(d["xi_hat_pitch"] == 0) and np.all(d["nn_yaw"] == 0)  # outputs it does not have read 0
    metrics = compute_metrics(d, 10.0)
    # It tracks, to a stated bound: on the ideal plant, after the transient, the rig-tuned LQR+I
    # follows the 10 / 25 deg sines under the paper's disturbance within 0.05 deg (pitch) and 0.15 deg
    # (yaw) at every sample (measured: 0.016 deg and 0.116 deg; RMS 0.010 and 0.075), unsaturated.
    for axis, bound in (("pitch", 0.05), ("yaw", 0.15)):
        assert metrics[axis]["max_abs_error"] < np.radians(bound), (axis, metrics[axis])
        assert metrics[axis]["saturated_fraction"] == 0.0
        assert metrics[axis]["rms_voltage"] > 1.0  # it works for it: gravity and the disturbance need volts

