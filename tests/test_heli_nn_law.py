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
    """A state of the first releases (weights, z3, u_prev, steps only) restores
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
], ids=["wrong shape", "pending mismatch"])
def test_foreign_state_is_refused(state, problem):
    law = AdaptiveNNLaw(LawParameters(nn_nodes=6))
    base = {"z3": [0.0, 0.0], "u_prev": [0.0, 0.0], "steps": 1}
    with pytest.raises(ValueError, match=problem):
        law.set_state(dict(base, **state))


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
