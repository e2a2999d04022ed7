"""The control law module against an independent matrix-form implementation
of the paper's equations and against values worked out by hand."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heli_nn_law import PRINTED, AdaptiveNNLaw, LawParameters, NominalModel, nominal_p, nominal_q, rbf_centres, saturate

H = 1e-3


def reference_law(params, steps_inputs, h=None):
    """Eqs (13), (15), (18)-(19) [reading of (20)], (29), (34), (35) in matrix
    form with numpy linear algebra; explicit Euler over each sample."""
    m = params.nominal
    k1 = np.diag([params.k1_pitch, params.k1_yaw])
    k2 = np.diag([params.k2_pitch, params.k2_yaw])
    F = np.diag([params.F_pitch, params.F_yaw])
    Finv = np.linalg.inv(F)
    C = rbf_centres(params.nn_nodes, params.nn_seed)
    scale = np.array([params.nn_scale_angle] * 2 + [params.nn_scale_rate] * 2
                     + [params.nn_scale_angle] * 2 + [params.nn_scale_rate] * 2 + [params.nn_scale_u] * 2)
    W = np.zeros((params.nn_nodes, 2))
    z3 = None
    u_prev = np.zeros(2)
    outputs = []
    H = globals()["H"] if h is None else h
    for (x1, x2, xd, xd_dot, xd_ddot) in steps_inputs:
        th = x1[0]
        mal2 = m.Ma * m.la ** 2
        jp, jy = m.Jp + mal2, m.Jy + mal2 * math.cos(th) ** 2
        Q = np.array([(-m.Ma * m.g * m.la * math.cos(th) - m.Dp * x2[0]
                       - mal2 * x2[1] ** 2 * math.sin(th) * math.cos(th)) / jp,
                      (-m.Dy * x2[1] + 2 * mal2 * x2[1] * x2[0] * math.sin(th) * math.cos(th)) / jy])
        P = np.array([[m.Kpp / jp, m.Kpy / jp], [m.Kyp / jy, m.Kyy / jy]])
        if z3 is None:
            z3 = x2.copy()
        z1 = x1 - xd
        alpha = -k1 @ z1 + xd_dot
        z2 = x2 - alpha
        alpha_dot = -k1 @ (x2 - xd_dot) + xd_ddot
        X = np.concatenate([x1, x2, xd, xd_dot, u_prev]) / scale
        Hx = np.exp(-np.sum((X - C) ** 2, axis=1) / params.nn_width ** 2)
        nn = Finv @ W.T @ Hx if params.use_nn else np.zeros(2)
        xi = F @ (x2 - z3) if params.use_observer else np.zeros(2)
        M = P @ P.T + params.gamma * np.eye(2)
        v = np.linalg.solve(M, -Q - nn + alpha_dot - z1 - k2 @ z2 - xi)
        u = P.T @ v
        if params.use_nn:
            W = W + H * params.Gamma_w * (np.outer(Hx, Finv @ z2) - params.sigma_1 * W)
        if params.use_observer:
            z3 = z3 + H * (Q + M @ v + nn + xi)
        u_prev = u
        sat = np.clip(u, -params.S_max, params.S_max)
        outputs.append(np.concatenate([sat, u, z1, xi, nn]))
    return np.array(outputs), W


def random_inputs(n, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * H
        xd = np.array([0.17 * math.sin(t), 0.44 * math.sin(t)])
        out.append((rng.normal(0, 0.2, 2), rng.normal(0, 0.5, 2), xd,
                    np.array([0.17 * math.cos(t), 0.44 * math.cos(t)]), -xd))
    return out


def run_law(params, inputs):
    law = AdaptiveNNLaw(params)
    rows = [law.step(*x1, *x2, *xd, *xd_dot, *xd_ddot, H) for (x1, x2, xd, xd_dot, xd_ddot) in inputs]
    # LawOutput order is (sat_p, sat_y, u_p, u_y, e_p, e_y, xi_p, xi_y, nn_p, nn_y)
    return np.array(rows), law


@pytest.mark.parametrize("use_observer,use_nn", [(True, True), (False, True), (True, False), (False, False)],
                         ids=["observer+nn", "nn only", "observer only", "neither"])
def test_law_matches_matrix_form(use_observer, use_nn):
    params = LawParameters(use_observer=use_observer, use_nn=use_nn, nn_nodes=12, S_max=5.0)
    inputs = random_inputs(200)
    got, law = run_law(params, inputs)
    expected, W = reference_law(params, inputs)
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert_allclose(law.weights, W, rtol=1e-9, atol=1e-15)
    if use_nn:
        assert np.abs(W).max() > 0  # the adaptive law actually moved the weights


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
    for x1, x2, xd, xdd, xddd in inputs[:30]:
        law.step(*x1, *x2, *xd, *xdd, *xddd, H)
    saved = law.get_state()
    tail = [law.step(*x1, *x2, *xd, *xdd, *xddd, H) for x1, x2, xd, xdd, xddd in inputs[30:]]
    other = AdaptiveNNLaw(params)
    other.set_state(saved)
    again = [other.step(*x1, *x2, *xd, *xdd, *xddd, H) for x1, x2, xd, xdd, xddd in inputs[30:]]
    assert tail == again  # bit-identical
    law.reset()
    assert law.steps == 0 and not law.weights.any()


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
    with pytest.raises(ValueError):
        AdaptiveNNLaw(params)


def test_weight_renormalisation_and_pending_folds_match_matrix_form():
    """A step so long that the sigma-decay factor goes negative forces the
    renormalisation path at every step; 40 steps also cross two folds."""
    params = LawParameters(nn_nodes=6, use_observer=False, Gamma_w=15.0, sigma_1=0.1)
    inputs = random_inputs(40, seed=4)
    law = AdaptiveNNLaw(params)
    got = np.array([law.step(*x1, *x2, *xd, *xdd, *xddd, 1.0) for x1, x2, xd, xdd, xddd in inputs])
    expected, w = reference_law(params, inputs, h=1.0)
    assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert_allclose(law.weights, w, rtol=1e-9)
