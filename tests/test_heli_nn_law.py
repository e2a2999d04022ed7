"""The control law module: the fast law against the matrix-form statement of
the paper's equations beside it (``MatrixFormLaw``), and both against values
worked out by hand."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heli_nn_law import (PRINTED, AdaptiveNNLaw, LawParameters, MatrixFormLaw, NominalModel, nominal_p,
                         nominal_q, rbf_centres, saturate)

H = 1e-3
# Every per-axis parameter differs between pitch and yaw, so that a pitch / yaw swap of
# k1, k2 or F in either implementation shows (test_axis_swap_is_detected proves it).
PER_AXIS = dict(k1_pitch=3.0, k1_yaw=7.0, k2_pitch=20.0, k2_yaw=45.0, F_pitch=30.0, F_yaw=60.0)
SWAPPED = dict(k1_pitch=7.0, k1_yaw=3.0, k2_pitch=45.0, k2_yaw=20.0, F_pitch=60.0, F_yaw=30.0)


def random_inputs(n, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * H
        xd = np.array([0.17 * math.sin(t), 0.44 * math.sin(t)])
        out.append((rng.normal(0, 0.2, 2), rng.normal(0, 0.5, 2), xd,
                    np.array([0.17 * math.cos(t), 0.44 * math.cos(t)]), -xd))
    return out


def run_law(law, inputs, h=H):
    """Rows of LawOutput (sat_p, sat_y, u_p, u_y, e_p, e_y, xi_p, xi_y, nn_p, nn_y)."""
    return np.array([law.step(*x1, *x2, *xd, *xd_dot, *xd_ddot, h) for (x1, x2, xd, xd_dot, xd_ddot) in inputs])


def closed_loop(law, steps, h=H):
    """The law on the nominal plant (1)-(2) with the paper's references and
    disturbance (explicit Euler at h): rows of its outputs."""
    m = NominalModel()
    x1, x2 = np.zeros(2), np.zeros(2)
    rows = []
    for k in range(steps):
        t = k * h
        a = np.array([math.pi / 18, 5 * math.pi / 36])
        xd, xd_dot, xd_ddot = a * math.sin(t), a * math.cos(t), -a * math.sin(t)
        out = law.step(*x1, *x2, *xd, *xd_dot, *xd_ddot, h)
        rows.append(out)
        d = np.array([-0.2 * math.sin(t), -0.1 * (math.sin(0.5 * t) + math.sin(0.2 * t))])
        x2_dot = (np.array(nominal_q(m, x1[0], x2[0], x2[1])) + np.array(nominal_p(m, x1[0])) @ out[:2] + d)
        x1, x2 = x1 + h * x2, x2 + h * x2_dot
    return np.array(rows)


MODES = [(True, True), (False, True), (True, False), (False, False)]
MODE_IDS = ["observer+nn", "nn only", "observer only", "neither"]


@pytest.mark.parametrize("use_observer,use_nn", MODES, ids=MODE_IDS)
def test_law_matches_matrix_form(use_observer, use_nn):
    """3000 samples of random inputs, saturation active, every per-axis
    parameter different on the two axes, the pending weight terms folded 187
    times.  Random inputs drive u to 1e5 V, so u is scaled down far enough
    for the NN to stay active (H > 0)."""
    params = LawParameters(use_observer=use_observer, use_nn=use_nn, nn_nodes=12, S_max=5.0, Gamma_w=200.0,
                           nn_scale_u=2e4, **PER_AXIS)
    inputs = random_inputs(3000)
    fast, matrix = AdaptiveNNLaw(params), MatrixFormLaw(params)
    got, expected = run_law(fast, inputs), run_law(matrix, inputs)
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert_allclose(fast.weights, matrix.weights, rtol=1e-9, atol=1e-15)
    assert (np.abs(got[:, 2:4]) > 5.0).any() and (np.abs(got[:, :2]) <= 5.0).all()  # saturation was active
    if use_nn:
        assert np.abs(matrix.weights).max() > 0  # the adaptive law actually moved the weights
        assert np.median(np.abs(got[:, 8:])) > 1e-3
    if use_observer:
        assert np.abs(got[:, 6:8]).max() > 1e-3


@pytest.mark.parametrize("use_observer,use_nn", MODES, ids=MODE_IDS)
def test_closed_loop_matches_matrix_form(use_observer, use_nn):
    """4 s of the paper's references on the nominal plant, the default design
    with per-axis gains: the states the law visits in a run, not random ones."""
    params = LawParameters(use_observer=use_observer, use_nn=use_nn, **PER_AXIS)
    got = closed_loop(AdaptiveNNLaw(params), 4000)
    expected = closed_loop(MatrixFormLaw(params), 4000)
    assert_allclose(got, expected, rtol=1e-8, atol=1e-11)
    assert np.abs(got[-1000:, 4:6]).max() < 0.01  # it tracks (so the comparison covers a working loop)


def test_axis_swap_is_detected():
    """The parameters above make a pitch / yaw swap in either law visible."""
    inputs = random_inputs(200)
    got = run_law(AdaptiveNNLaw(LawParameters(nn_nodes=12, **PER_AXIS)), inputs)
    swapped = run_law(MatrixFormLaw(LawParameters(nn_nodes=12, **SWAPPED)), inputs)
    assert not np.allclose(got, swapped, rtol=1e-3)
    for name in ("k1", "k2", "F"):  # each gain alone
        one = dict(PER_AXIS, **{f"{name}_pitch": PER_AXIS[f"{name}_yaw"], f"{name}_yaw": PER_AXIS[f"{name}_pitch"]})
        assert not np.allclose(got, run_law(MatrixFormLaw(LawParameters(nn_nodes=12, **one)), inputs), rtol=1e-3)


def test_hover_at_rest_by_hand():
    """theta = phi = 0, at rest, zero references: z1 = z2 = 0, alpha_dot = 0, the
    NN weights are zero and Xi(0) = 0, so v = (P P^T + gamma I)^-1 (-Q)."""
    m = NominalModel()
    law = AdaptiveNNLaw(LawParameters(**PRINTED))
    out = law.step(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, H)
    jp = 0.0215 + 1.075 * 0.002 ** 2
    jy = 0.0237 + 1.075 * 0.002 ** 2
    q1 = -1.075 * 9.81 * 0.002 / jp  # gravity, about -0.981 rad/s^2
    assert q1 == pytest.approx(-0.98082, abs=1e-4)
    p = np.array([[0.0011 / jp, 0.0021 / jp], [-0.0027 / jy, 0.0022 / jy]])
    mm = p @ p.T + 0.1 * np.eye(2)
    det = mm[0, 0] * mm[1, 1] - mm[0, 1] ** 2
    v1 = (mm[1, 1] * -q1) / det
    v2 = (-mm[0, 1] * -q1) / det
    u = (p[0, 0] * v1 + p[1, 0] * v2, p[0, 1] * v1 + p[1, 1] * v2)
    assert_allclose([out.u_pitch, out.u_yaw], u, rtol=1e-12)
    assert_allclose([out.e_pitch, out.e_yaw, out.xi_hat_pitch, out.xi_hat_yaw, out.nn_pitch, out.nn_yaw],
                    0.0, atol=0)
    assert nominal_q(m, 0, 0, 0) == pytest.approx((q1, 0.0))
    assert nominal_p(m, 0)[0] == pytest.approx((p[0, 0], p[0, 1]))


def test_saturation_clips_and_reports_unsaturated_u():
    law = AdaptiveNNLaw(LawParameters(S_max=0.5, use_nn=False))
    out = law.step(0.2, -0.3, 0, 0, 0, 0, 0, 0, 0, 0, H)
    assert abs(out.u_pitch) > 0.5 and abs(out.u_yaw) > 0.5
    assert (out.sat_u_pitch, out.sat_u_yaw) == (math.copysign(0.5, out.u_pitch), math.copysign(0.5, out.u_yaw))
    assert saturate(3.0, 2.0) == 2.0 and saturate(-3.0, 2.0) == -2.0 and saturate(1.5, 2.0) == 1.5


def test_nn_input_uses_previous_u():
    """The algebraic loop of (15) is broken with the previous sample's u."""
    params = LawParameters(nn_nodes=8)
    law = AdaptiveNNLaw(params)
    first = law.step(0.1, 0.2, 0.0, 0.0, 0, 0, 0, 0, 0, 0, H)
    assert law.u_prev == [first.u_pitch, first.u_yaw]
    weights = law.weights.copy()
    second = law.step(0.1, 0.2, 0.0, 0.0, 0, 0, 0, 0, 0, 0, H)
    x = np.array([0.1, 0.2, 0, 0, 0, 0, 0, 0, first.u_pitch, first.u_yaw])
    hvec = law.basis(x)
    assert_allclose([second.nn_pitch, second.nn_yaw], (hvec @ weights) / np.array([params.F_pitch, params.F_yaw]),
                    rtol=1e-12)
    x_wrong = x.copy()
    x_wrong[8:] = 0.0
    assert not np.allclose(law.basis(x_wrong) @ weights, hvec @ weights, rtol=1e-6)


def test_state_round_trip_and_reset():
    params = LawParameters(nn_nodes=6)
    inputs = random_inputs(60, seed=9)
    law = AdaptiveNNLaw(params)
    run_law(law, inputs[:37])  # 37 = two folds and five pending terms
    saved, weights = law.get_state(), law.weights
    assert len(saved["pending_h"]) == 5
    tail = run_law(law, inputs[37:])
    other = AdaptiveNNLaw(params)
    other.set_state(saved)
    assert other.get_state() == saved
    assert_allclose(other.weights, weights, rtol=0, atol=0)
    again = run_law(other, inputs[37:])
    assert (tail == again).all()  # bit-identical
    law.reset()
    assert law.steps == 0 and not law.weights.any()


def test_state_without_pending_terms_restores():
    """A state without the pending terms (weights, z3, u_prev, steps only) restores
    with W_hat = weights and continues as the matrix form does from there."""
    params = LawParameters(nn_nodes=6, **PER_AXIS)
    inputs = random_inputs(80, seed=2)
    matrix = MatrixFormLaw(params)
    run_law(matrix, inputs[:40])
    old = {"weights": matrix.weights.tolist(), "z3": matrix.z3.tolist(), "u_prev": matrix.u_prev.tolist(),
           "steps": 40}
    law = AdaptiveNNLaw(params)
    law.set_state(old)
    assert_allclose(law.weights, matrix.weights, rtol=0, atol=0)
    assert_allclose(run_law(law, inputs[40:]), run_law(matrix, inputs[40:]), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("state,problem", [
    ({"weights": [[0.0, 0.0]] * 5}, "weights given"),
    ({"weights": [[0.0, 0.0]] * 6, "pending_h": [[0.0] * 6] * 2, "pending_c": [[0.0, 0.0]]}, "inconsistent"),
    # 16 pending updates: the law folds them at 16, so no state of its own holds that many
    ({"weights": [[0.0, 0.0]] * 6, "pending_h": [[0.0] * 6] * 16, "pending_c": [[0.0, 0.0]] * 16}, "inconsistent"),
], ids=["wrong shape", "pending mismatch", "pending full"])
def test_foreign_state_is_refused(state, problem):
    law = AdaptiveNNLaw(LawParameters(nn_nodes=6))
    base = {"z3": [0.0, 0.0], "u_prev": [0.0, 0.0], "steps": 1}
    with pytest.raises(ValueError, match=problem):
        law.set_state(dict(base, **state))


def test_a_state_with_fifteen_pending_updates_restores():
    """The most pending rank-one updates a law's own state holds (15: it folds at 16) restore, and the
    restored law is W_hat = weights + pending_h^T pending_c."""
    law = AdaptiveNNLaw(LawParameters(nn_nodes=6))
    h = np.arange(90, dtype=float).reshape(15, 6) / 90.0
    c = np.linspace(-1.0, 1.0, 30).reshape(15, 2)
    law.set_state({"weights": [[0.5, -0.5]] * 6, "pending_h": h.tolist(), "pending_c": c.tolist(),
                   "z3": [0.0, 0.0], "u_prev": [0.0, 0.0], "steps": 15})
    assert_allclose(law.weights, np.full((6, 2), [0.5, -0.5]) + h.T @ c, rtol=1e-12, atol=1e-15)


def test_centres_reproducible_from_seed():
    assert_allclose(rbf_centres(5, 7), rbf_centres(5, 7), rtol=0, atol=0)
    assert not np.allclose(rbf_centres(5, 7), rbf_centres(5, 8))
    c = rbf_centres(1000, 1)
    assert c.min() >= -1 and c.max() <= 1 and c.shape == (1000, 10)


@pytest.mark.parametrize("changes,names", [
    ({"k1_pitch": 0.0}, ["k1_pitch"]),
    ({"gamma": -1.0, "S_max": float("nan")}, ["gamma", "S_max"]),
    ({"nn_nodes": 0}, ["nn_nodes"]),
    ({"nominal": NominalModel(Jp=-1.0)}, ["Jp_nom"]),
], ids=["zero gain", "two problems", "no nodes", "bad nominal"])
def test_invalid_parameters_are_all_reported(changes, names):
    params = LawParameters(**changes)
    problems = params.problems()
    assert len(problems) == len(names)
    for name, problem in zip(names, problems):
        assert problem.startswith(name)
    for law in (AdaptiveNNLaw, MatrixFormLaw):
        with pytest.raises(ValueError, match=names[0]):
            law(params)


def test_weight_renormalisation_and_pending_folds_match_matrix_form():
    """A step so long that the sigma-decay factor goes negative forces the
    renormalisation path at every step; 40 steps also cross two folds."""
    params = LawParameters(nn_nodes=6, use_observer=False, Gamma_w=15.0, sigma_1=0.1, **PER_AXIS)
    inputs = random_inputs(40, seed=4)
    law, matrix = AdaptiveNNLaw(params), MatrixFormLaw(params)
    assert_allclose(run_law(law, inputs, h=1.0), run_law(matrix, inputs, h=1.0), rtol=1e-9, atol=1e-12)
    assert_allclose(law.weights, matrix.weights, rtol=1e-9)


def test_basis_is_the_same_in_both_forms():
    params = LawParameters(nn_nodes=9)
    x = np.random.default_rng(1).normal(0, 0.3, 10)
    h = AdaptiveNNLaw(params).basis(x)
    assert_allclose(h, MatrixFormLaw(params).basis(x), rtol=1e-12)
    c = rbf_centres(9, params.nn_seed)
    scale = np.array([0.5, 0.5, 1, 1, 0.5, 0.5, 1, 1, 24, 24])
    assert_allclose(h, [math.exp(-sum((x[i] / scale[i] - c[j, i]) ** 2 for i in range(10)) / 4.0) for j in range(9)],
                    rtol=1e-12)


# -- per-axis parameters, parameter checks and saturation, through the public API only --------------
# (LawParameters, AdaptiveNNLaw.step / get_state / set_state, saturate): these hold for any
# implementation of the law, however its internals are organised.
ASYMMETRIC_NOMINAL = NominalModel(Jp=0.019, Jy=0.027, Ma=1.21, Dp=0.0093, Dy=0.031, la=0.0042, Kpp=0.0013,
                                  Kpy=0.0018, Kyp=-0.0024, Kyy=0.0026, g=9.79)
# every per-axis design parameter differs between the axes, and so do the NN's scales
ASYMMETRIC_DESIGN = dict(k1_pitch=3.1, k1_yaw=5.3, k2_pitch=21.0, k2_yaw=33.0, F_pitch=41.0, F_yaw=67.0,
                         gamma=0.013, Gamma_w=11.0, sigma_1=0.07, S_max=120.0, nn_nodes=10, nn_width=1.7,
                         nn_seed=5, nn_scale_angle=0.4, nn_scale_rate=1.5, nn_scale_u=20.0)


def run_public(params, inputs, h=H):
    law = AdaptiveNNLaw(params)
    return np.array([law.step(*x1, *x2, *xd, *xdd, *xddd, h) for x1, x2, xd, xdd, xddd in inputs])


def reference_law(params, inputs, h=H):
    """The matrix form's outputs over ``inputs`` and its final weights."""
    law = MatrixFormLaw(params)
    return run_law(law, inputs, h), law.weights


@pytest.mark.parametrize("use_observer,use_nn", [(True, True), (False, True), (True, False)],
                         ids=["observer+nn", "nn only", "observer only"])
def test_asymmetric_axes_match_matrix_form(use_observer, use_nn):
    """Pitch and yaw differ in every design and nominal parameter, so reading one axis's value for the
    other's (k1, k2, F, Jp/Jy, Dp/Dy, Kpp/Kpy/Kyp/Kyy, ...) changes the outputs."""
    params = LawParameters(nominal=ASYMMETRIC_NOMINAL, use_observer=use_observer, use_nn=use_nn,
                           **ASYMMETRIC_DESIGN)
    inputs = random_inputs(120, seed=11)
    got = run_public(params, inputs)
    expected, _ = reference_law(params, inputs)
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert np.mean(np.abs(got[:, 2:4]) > params.S_max) > 0.05  # some samples saturate ...
    assert np.mean(np.abs(got[:, 2:4]) < params.S_max) > 0.05  # ... and some do not
    if use_nn:
        assert np.abs(got[-1, 8:10]).min() > 0  # the NN term has grown on both axes
    if use_observer:
        assert np.abs(got[-1, 6:8]).min() > 0


@pytest.mark.parametrize("name", ["k1_pitch", "k1_yaw", "k2_pitch", "k2_yaw", "F_pitch", "F_yaw"])
def test_each_per_axis_parameter_acts_on_its_own_axis(name):
    """Changing one axis's gain changes that axis's control at once; the other axis only through the
    coupling of P (its error terms are unchanged)."""
    base = dict(ASYMMETRIC_DESIGN)
    inputs = random_inputs(30, seed=2)
    a = run_public(LawParameters(nominal=ASYMMETRIC_NOMINAL, **base), inputs)
    b = run_public(LawParameters(nominal=ASYMMETRIC_NOMINAL, **dict(base, **{name: base[name] * 1.3})), inputs)
    expected, _ = reference_law(LawParameters(nominal=ASYMMETRIC_NOMINAL, **dict(base, **{name: base[name] * 1.3})),
                                inputs)
    assert_allclose(b, expected, rtol=1e-9, atol=1e-12)
    assert not np.allclose(a[:, 2:4], b[:, 2:4], rtol=1e-6, atol=0)


def test_pending_weight_updates_survive_a_state_round_trip():
    """get_state / set_state at every sample of a long run (across any internal batching of the weight
    updates) continues bit for bit, and the state is plain JSON."""
    import json
    params = LawParameters(nominal=ASYMMETRIC_NOMINAL, **ASYMMETRIC_DESIGN)
    inputs = random_inputs(70, seed=6)
    law = AdaptiveNNLaw(params)
    straight = [law.step(*x1, *x2, *xd, *xdd, *xddd, H) for x1, x2, xd, xdd, xddd in inputs]
    hopping = AdaptiveNNLaw(params)
    rows = []
    for x1, x2, xd, xdd, xddd in inputs:
        fresh = AdaptiveNNLaw(params)
        fresh.set_state(json.loads(json.dumps(hopping.get_state())))
        hopping = fresh
        rows.append(hopping.step(*x1, *x2, *xd, *xdd, *xddd, H))
    assert rows == straight
    expected, _ = reference_law(params, inputs)
    assert_allclose(np.array(rows), expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("h", [1e-3, 0.37, 1.0, 40.0], ids=["1 ms", "0.37 s", "1 s", "decay below zero"])
def test_long_steps_match_matrix_form(h):
    """Steps so long that the sigma-decay factor 1 - h Gamma_w sigma_1 is small or negative."""
    params = LawParameters(nominal=ASYMMETRIC_NOMINAL, use_observer=False, **ASYMMETRIC_DESIGN)
    inputs = random_inputs(45, seed=8)
    got = run_public(params, inputs, h=h)
    expected, _ = reference_law(params, inputs, h=h)
    assert_allclose(got, expected, rtol=1e-8, atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_saturate_boundaries():
    assert saturate(2.0, 2.0) == 2.0 and saturate(-2.0, 2.0) == -2.0
    assert saturate(2.0000001, 2.0) == 2.0 and saturate(-2.0000001, 2.0) == -2.0
    assert saturate(1.9999999, 2.0) == 1.9999999 and saturate(-1.9999999, 2.0) == -1.9999999
    assert saturate(0.0, 2.0) == 0.0 and saturate(-1e300, 24.0) == -24.0


POSITIVE = ["k1_pitch", "k1_yaw", "k2_pitch", "k2_yaw", "gamma", "F_pitch", "F_yaw", "Gamma_w", "sigma_1", "S_max",
            "nn_width", "nn_scale_angle", "nn_scale_rate", "nn_scale_u"]


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), -float("inf")],
                         ids=["0", "negative", "nan", "inf", "-inf"])
def test_positive_parameters_at_their_boundaries(name, value):
    problems = LawParameters(**{name: value}).problems()
    assert len(problems) == 1 and problems[0].startswith(name), problems
    with pytest.raises(ValueError, match=name):
        AdaptiveNNLaw(LawParameters(**{name: value}))
    assert LawParameters(**{name: 1e-3}).problems() == []


@pytest.mark.parametrize("name,bad,good", [("nn_nodes", 0, 1), ("nn_nodes", -3, 2), ("nn_nodes", 2.0, 3),
                                           ("nn_seed", -1, 0)],
                         ids=["no nodes", "negative nodes", "float nodes", "negative seed"])
def test_integer_parameters_at_their_boundaries(name, bad, good):
    problems = LawParameters(**{name: bad}).problems()
    assert len(problems) == 1 and problems[0].startswith(name)
    assert LawParameters(**{name: good}).problems() == []


NOMINAL_FIELDS = ["Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy", "g"]


@pytest.mark.parametrize("name", NOMINAL_FIELDS)
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
def test_nominal_values_must_be_finite(name, value):
    import dataclasses
    problems = LawParameters(nominal=dataclasses.replace(NominalModel(), **{name: value})).problems()
    assert len(problems) == 1 and problems[0].startswith(f"{name}_nom"), problems


@pytest.mark.parametrize("name,value,valid", [
    ("Jp", 0.0, False), ("Jp", -0.01, False), ("Jy", 0.0, False), ("Jy", -0.01, False), ("g", 0.0, False),
    ("g", -9.81, False), ("Ma", -0.1, False), ("la", -0.001, False), ("Dp", -0.001, False), ("Dy", -0.001, False),
    ("Ma", 0.0, True), ("la", 0.0, True), ("Dp", 0.0, True), ("Dy", 0.0, True), ("Jp", 1e-4, True),
    ("Jy", 1e-4, True), ("g", 1e-3, True), ("Kyp", 0.0, True)])
def test_nominal_signs_at_their_boundaries(name, value, valid):
    import dataclasses
    problems = LawParameters(nominal=dataclasses.replace(NominalModel(), **{name: value})).problems()
    if valid:
        assert problems == []
    else:
        assert len(problems) == 1 and problems[0].startswith(f"{name}_nom"), problems


def test_tiny_gamma_with_a_rank_deficient_nominal_p_is_refused():
    """(34) inverts P P^T + gamma I: with P rank-deficient (Kpp Kyy = Kpy Kyp) a tiny gamma leaves it
    numerically singular, which is reported once; a larger gamma, or Table 1's full-rank P, is fine."""
    import dataclasses
    nominal = dataclasses.replace(NominalModel(), Kpp=0.002, Kpy=0.001, Kyp=0.004, Kyy=0.002)
    problems = LawParameters(nominal=nominal, gamma=1e-30).problems()
    assert len(problems) == 1 and problems[0].startswith("gamma")
    assert LawParameters(nominal=nominal, gamma=1e-3).problems() == []
    assert LawParameters(gamma=1e-30).problems() == []
    with pytest.raises(ValueError, match="gamma"):
        AdaptiveNNLaw(LawParameters(nominal=nominal, gamma=1e-30))


def test_tuned_defaults_are_the_documented_trial():
    """LawParameters' design defaults are the best trial of nn_rig.toml rounded to three digits, on both
    axes (scenarios/tuning/README.md), and PRINTED is the paper's Section 4 as paper_case1.toml states it."""
    import csv
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    rows = list(csv.DictReader((root / "docs" / "tuning" / "nn_rig" / "trials.csv").open()))
    trial = min((r for r in rows if r["status"] == "ok"), key=lambda r: float(r["score"]))
    d = LawParameters()
    for name, column in [("gamma", "gamma"), ("Gamma_w", "Gamma_w"), ("sigma_1", "sigma_1"), ("k1_pitch", "k1"),
                         ("k1_yaw", "k1"), ("k2_pitch", "k2"), ("k2_yaw", "k2"), ("F_pitch", "F"), ("F_yaw", "F")]:
        assert getattr(d, name) == float(f"{float(trial[column]):.3g}"), name
    assert (d.S_max, d.nn_nodes, d.nn_width, d.nn_seed) == (24.0, 32, 2.0, 1)
    assert (d.nn_scale_angle, d.nn_scale_rate, d.nn_scale_u) == (0.5, 1.0, 24.0)
    assert d.use_observer is True and d.use_nn is True and d.nominal == NominalModel()
    import tomllib
    with open(root / "scenarios" / "paper_case1.toml", "rb") as fh:
        stated = tomllib.load(fh)["controller"]
    assert PRINTED == {k: v for k, v in stated.items() if not isinstance(v, bool)}


@pytest.mark.parametrize("value", [None, "1.0", [1.0]], ids=["None", "string", "list"])
def test_non_numbers_are_problems_not_exceptions(value):
    import dataclasses
    for name in ("k2_yaw", "nn_nodes", "nn_seed"):
        problems = LawParameters(**{name: value}).problems()
        assert len(problems) == 1 and problems[0].startswith(name), (name, problems)
    for name in ("Jy", "Dy", "Kyp"):
        problems = LawParameters(nominal=dataclasses.replace(NominalModel(), **{name: value})).problems()
        assert len(problems) == 1 and problems[0].startswith(f"{name}_nom"), (name, problems)


def _condition(nominal, gamma, theta):
    """cond(P P^T + gamma I) with P of (7) written out here."""
    mal2 = nominal.Ma * nominal.la ** 2
    jp, jy = nominal.Jp + mal2, nominal.Jy + mal2 * math.cos(theta) ** 2
    p = np.array([[nominal.Kpp / jp, nominal.Kpy / jp], [nominal.Kyp / jy, nominal.Kyy / jy]])
    return np.linalg.cond(p @ p.T + gamma * np.eye(2))


@pytest.mark.parametrize("nominal,worst", [
    # yaw inertia tiny without the arm: the yaw row dominates at theta = pi/2 only
    (NominalModel(Jp=1e-3, Jy=1e-7, Ma=1.0, la=1.0, Kpp=1.0, Kpy=0.0, Kyp=0.0, Kyy=1.0), math.pi / 2),
    # the arm dominates the yaw inertia: the yaw row is smallest at theta = 0 only
    (NominalModel(Jp=1.0, Jy=1.0, Ma=1.73e6, la=1.0, Kpp=1.73e6, Kpy=0.0, Kyp=0.0, Kyy=1.0), 0.0),
], ids=["worst at pi/2", "worst at 0"])
def test_conditioning_is_checked_at_both_extremes_of_the_yaw_inertia(nominal, worst):
    """Jy + Ma la^2 cos^2(theta) ranges between its values at theta = 0 and pi/2, and so does the
    conditioning of P P^T + gamma I: the check must look at both ends."""
    gamma = 1e-30
    assert _condition(nominal, gamma, worst) > 1e12
    assert all(_condition(nominal, gamma, t) < 1e12 for t in (math.pi / 2 - worst, 1.0, math.pi / 3, math.pi, 2 * math.pi)
               if abs(t - worst) > 1e-9 and abs(abs(t - worst) - math.pi) > 1e-9 and abs(t - worst - 2 * math.pi) > 1e-9)
    problems = LawParameters(nominal=nominal, gamma=gamma).problems()
    assert len(problems) == 1 and problems[0].startswith("gamma"), problems


@pytest.mark.parametrize("axis", ["pitch", "yaw"])
def test_gamma_equal_to_a_diagonal_element_of_ppt_is_accepted(axis):
    """The conditioning check adds gamma to both diagonal elements of P P^T: with decoupled thrust
    (Kpy = Kyp = 0) and gamma equal to one axis' own (P P^T)_ii at theta = 0, P P^T + gamma I is
    diag(2 gamma, ...), well conditioned; a check that subtracted gamma would see a zero there."""
    import dataclasses
    nominal = dataclasses.replace(NominalModel(), Kpy=0.0, Kyp=0.0)
    (p11, p12), (p21, p22) = nominal_p(nominal, 0.0)
    gamma = p11 * p11 + p12 * p12 if axis == "pitch" else p21 * p21 + p22 * p22
    assert LawParameters(nominal=nominal, gamma=gamma).problems() == []


@pytest.mark.parametrize("zero_row", ["pitch", "yaw"])
def test_gamma_alone_conditions_a_rank_deficient_p(zero_row):
    """With one row of P zero, P P^T has a zero eigenvalue along that axis and gamma alone keeps
    P P^T + gamma I invertible: cond = (|row|^2 + gamma) / gamma.  A gamma a little above the
    1e12 boundary is accepted, one a little below is refused."""
    import dataclasses
    zero = dict(Kpp=0.0, Kpy=0.0) if zero_row == "pitch" else dict(Kyp=0.0, Kyy=0.0)
    nominal = dataclasses.replace(NominalModel(), **zero)
    rows = [r for t in (0.0, math.pi / 2) for r in nominal_p(nominal, t)]
    largest = max(r[0] ** 2 + r[1] ** 2 for r in rows)  # the worse end of the two checked angles
    boundary = largest / (1e12 - 1)
    assert LawParameters(nominal=nominal, gamma=4 * boundary).problems() == []
    problems = LawParameters(nominal=nominal, gamma=boundary / 4).problems()
    assert len(problems) == 1 and problems[0].startswith("gamma"), problems


def test_weights_set_are_the_weights_read_and_used():
    """W_hat assigned through ``weights`` is read back as is and is what the NN term uses (F^-1 W^T H)."""
    params = LawParameters(nominal=ASYMMETRIC_NOMINAL, use_observer=False, **ASYMMETRIC_DESIGN)
    rng = np.random.default_rng(12)
    w = rng.normal(0, 3.0, (params.nn_nodes, 2))
    law = AdaptiveNNLaw(params)
    law.weights = w
    assert_allclose(law.weights, w, rtol=1e-15, atol=0)
    x = np.array([0.1, -0.2, 0.3, -0.1, 0.05, 0.02, 0.0, 0.1, 0.0, 0.0])
    out = law.step(*x[:8], 0.0, 0.0, H)
    scale = np.array([params.nn_scale_angle] * 2 + [params.nn_scale_rate] * 2 + [params.nn_scale_angle] * 2
                     + [params.nn_scale_rate] * 2 + [params.nn_scale_u] * 2)
    hx = np.exp(-np.sum((x / scale - rbf_centres(params.nn_nodes, params.nn_seed)) ** 2, axis=1) / params.nn_width ** 2)
    expected = (hx @ w) / np.array([params.F_pitch, params.F_yaw])
    assert_allclose([out.nn_pitch, out.nn_yaw], expected, rtol=1e-12)


def test_a_step_whose_decay_factor_is_exactly_zero():
    """h Gamma_w sigma_1 = 1: explicit Euler forgets the old weights completely (W <- h Gamma_w H (F^-1 z2)^T),
    and the law stays finite and equal to the matrix form."""
    params = LawParameters(nominal=ASYMMETRIC_NOMINAL, use_observer=False,
                           **dict(ASYMMETRIC_DESIGN, Gamma_w=10.0, sigma_1=0.1))
    assert 1.0 - 1.0 * params.Gamma_w * params.sigma_1 == 0.0
    inputs = random_inputs(20, seed=13)
    got = run_public(params, inputs, h=1.0)
    expected, _ = reference_law(params, inputs, h=1.0)
    assert np.all(np.isfinite(got))
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_the_step_reads_its_constants_by_their_names():
    """The step unpacks the law's constants into locals named as _Constants' fields, in their order,
    and the constants are the parameters they are named after."""
    import ast
    import inspect
    import textwrap
    import heli_nn_law
    tree = ast.parse(textwrap.dedent(inspect.getsource(AdaptiveNNLaw.step)))
    unpack = next(n for n in ast.walk(tree) if isinstance(n, ast.Assign)
                  and isinstance(n.value, ast.Attribute) and n.value.attr == "_constants")
    assert tuple(t.id for t in unpack.targets[0].elts) == heli_nn_law._Constants._fields
    law = AdaptiveNNLaw(LawParameters())
    c, p = law.constants, law.params
    assert type(law._constants) is tuple and law._constants == tuple(c)
    assert (c.k1p, c.k2y, c.f_y, c.gamma, c.s_max, c.use_obs) == (p.k1_pitch, p.k2_yaw, p.F_yaw, p.gamma, p.S_max,
                                                                   p.use_observer)
    assert c.decay_rate == p.Gamma_w * p.sigma_1 and c.jy0 == p.nominal.Jy

