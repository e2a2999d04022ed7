"""Adaptive RBF neural-network control law with a disturbance observer.

The control law of Zhang, Yang, Zhao and Hong, "Adaptive Neural Network
Control of a 2-DOF Helicopter System with Input Saturation" (equation numbers
are the paper's), as plain discrete-time objects: no FMI, no I/O.  The FMU
adapter ``heli_controller_fmu`` is a thin shell around :class:`AdaptiveNNLaw`.

One law, written twice, side by side in this module:

* :class:`MatrixFormLaw` states it as the paper does: 2-vectors, 2 x 2
  matrices, a q x 2 weight matrix updated every sample, numpy linear algebra.
  Read it first.
* :class:`AdaptiveNNLaw` is the same law for a 1 kHz loop inside a pythonfmu
  FMU, and the one the FMU runs: scalar arithmetic where the vectors have two
  entries, and the weight estimate in a low-rank form (see the class) so that
  a sample costs four numpy calls.  ``tests/test_heli_nn_law.py`` holds the
  two equal to rounding over long runs.

Signals (SI units throughout):

* ``x1 = [theta, phi]`` pitch and yaw angle [rad]
* ``x2 = [theta_dot, phi_dot]`` angular rates [rad/s]
* ``xd, xd_dot, xd_ddot`` reference and its first two derivatives
  [rad, rad/s, rad/s^2]
* ``u`` the control before saturation, ``sat(u)`` the applied voltages [V]

The law at each sample t_n, with the names its pieces have in
:meth:`AdaptiveNNLaw.step` (suffix ``p`` or ``1``: pitch, ``y`` or ``2``: yaw)::

    (29)       z1 = x1 - xd                                z1p, z1y
               z2 = x2 - alpha, alpha = -k1 z1 + xd_dot    z2p, z2y
               alpha_dot = -k1 (x2 - xd_dot) + xd_ddot     adot_p, adot_y
    (6), (7)   Q(x1, x2), P(x1) of the nominal model       q1, q2; p11, p12, p21, p22
    (9)        M = P P^T + gamma I (symmetric)             m11, m12, m22; det = |M|
    (15)       X = [x1, x2, xd, xd_dot, u of t_n-1]        features = [X, X*X, 1]
    (13)       H_j = exp(-|S X - c_j|^2 / b^2)             basis (q values)
               F^-1 W_hat^T H                              nn_p, nn_y
    (18)-(19)  Xi_hat = F (x2 - z3), read as in (20)       xi_p, xi_y
    (34)       r = -Q - F^-1 W_hat^T H + alpha_dot - z1    r1, r2
                   - k2 z2 - Xi_hat
               v = M^-1 r                                  v1, v2 (Cramer's rule)
    Remark 1   u = P^T v                                   u1, u2
    (8)        sat(u) = u clipped to [-S_max, S_max]       sat_u1, sat_u2

    then over the sample period h (explicit Euler, derivatives at t_n):

    (35)       W_hat += h Gamma_w (H (F^-1 z2)^T           decay *= 1 - h Gamma_w sigma_1 (the
                       - sigma_1 W_hat)                    sigma-modification), and one pending
                                                           rank-one term H c^T (see the class)
    (19)       z3 += h (Q + M v + F^-1 W_hat^T H + Xi_hat) z3[0], z3[1]

S = diag(1 / nn_scale_*) is the input scaling, c_j the centres
(:func:`rbf_centres`), b the common width ``nn_width``.  The exponents of all
nodes are one matrix-vector product, ``basis_matrix @ features``, with
-|S X - c_j|^2 / b^2 = (2 c_j . S X - |S X|^2 - |c_j|^2) / b^2 expanded.

Choices where the paper is silent or inconsistent (each is documented in the
README as well):

* Observer reading.  (18) as printed, ``dXi/dt = F (x2 - z3)``, cannot yield
  (20), ``dXi/dt = F (x2_dot - z3_dot)``; (20) follows from the algebraic
  form ``Xi = F (x2 - z3)`` with only z3 integrated by (19).  We implement
  that reading.  z3 starts at the first measured x2, so Xi(0) = 0.
* Algebraic loop.  The NN input (15) contains u, which the law computes from
  the NN output.  We use the previous sample's u (zero at the first sample).
* Adaptive law (35) prints ``H F^-1 z2^T``, which has no consistent matrix
  dimensions for q > 2; the Lyapunov argument of (37)-(38) needs
  ``H (F^-1 z2)^T`` (q x 2), which equals ``H z2^T F^-1`` for symmetric F.
* k3 of (23)-(45) appears only in the stability proof; it has no role in the
  law and is not a parameter.
* Q and P are evaluated with the controller's own nominal plant parameters;
  a mismatch with the real plant is the uncertainty (Delta Q, Delta P) of (4).
* RBF network: q nodes (``nn_nodes``), centres drawn uniformly in [-1, 1]^10
  from ``nn_seed`` in the scaled input space, one common width ``nn_width``.
  Inputs are scaled per signal kind (angles by ``nn_scale_angle`` [rad],
  rates by ``nn_scale_rate`` [rad/s], u by ``nn_scale_u`` [V]) so that the
  operating region maps into the unit box.  Initial weights are zero.
* Discretisation.  At each sample the outputs are computed from the current
  measurements and state; then W and z3 are advanced over the sample period
  h by explicit Euler with the derivatives evaluated at that sample (the law
  is a sampled-data controller with zero-order hold on its output).

This module must not import anything FMI-related: it is imported both inside
the FMU and directly by tests.  The nominal model (Q, P, Table 1) is in
``heli_nominal``, shared with the baseline controller.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, fields
from typing import List, NamedTuple

import numpy as np

from heli_nominal import NominalModel, nominal_p, nominal_q

__all__ = [
    "PRINTED",
    "NN_MAX_NODES",
    "NominalModel",
    "LawParameters",
    "LawOutput",
    "AdaptiveNNLaw",
    "MatrixFormLaw",
    "nominal_q",
    "nominal_p",
    "rbf_centres",
    "saturate",
]

NN_INPUTS = 10  # X = [x1 (2), x2 (2), xd (2), xd_dot (2), u (2)]  (15)
# The most RBF nodes: the C twin keeps its weights in the instance (a byte-copy FMU
# state, no heap after instantiation), so both twins bound the network alike.
NN_MAX_NODES = 1024


def saturate(u: float, s_max: float) -> float:
    """sat(u) of (8): clip ``u`` [V] to [-s_max, s_max]."""
    if u >= s_max:
        return s_max
    if u <= -s_max:
        return -s_max
    return u


def rbf_centres(nodes: int, seed: int) -> np.ndarray:
    """RBF centres, shape (nodes, 10), uniform in [-1, 1] (scaled input space).

    Reproducible from ``seed`` with numpy's PCG64 generator.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    return rng.uniform(-1.0, 1.0, size=(nodes, NN_INPUTS))


# The paper's Section 4 design values (k3 = 6 has no role in the law).
PRINTED = dict(k1_pitch=15.0, k1_yaw=15.0, k2_pitch=20.0, k2_yaw=20.0, gamma=0.1, F_pitch=15.0, F_yaw=15.0,
               Gamma_w=15.0, sigma_1=0.1, S_max=24.0)


@dataclass
class LawParameters:
    """Design parameters of the law.

    The defaults of the design parameters (``k1_*``, ``k2_*``, ``gamma``,
    ``F_*``, ``Gamma_w``, ``sigma_1``) are the best design of
    ``scenarios/tuning/nn_rig.toml`` (the rig targets on the worst of three
    scenarios on ten rig-like plants: encoders, angle noise, a thrust lag of
    0-100 ms, pitch stops, +-20 % physical parameters; and 0.1 deg on the
    ideal plant), rounded to three digits (scenarios/tuning/README.md).  The design tuned on
    ideal plants is ``scenarios/ideal_tuned.toml``; the paper's
    printed Section 4 values are in ``PRINTED`` and in
    ``scenarios/paper_case1.toml``.  ``S_max`` and the NN structure are the
    paper's (the structure is the reproduction's choice, the paper gives none).

    ``k1_*`` [1/s] and ``k2_*`` [1/s] are the diagonal gains of (29) and
    (34); ``gamma`` [-] regularises P P^T in (9); ``F_*`` [1/s] is the
    observer / NN scaling F of (10), (18); ``Gamma_w`` [-] the adaptation
    gain (Gamma_w I) of (35); ``sigma_1`` [-] its sigma-modification;
    ``S_max`` [V] the saturation bound of (8).
    """

    k1_pitch: float = 4.07
    k1_yaw: float = 4.07
    k2_pitch: float = 4.63
    k2_yaw: float = 4.63
    gamma: float = 0.00399
    F_pitch: float = 5.24
    F_yaw: float = 5.24
    Gamma_w: float = 84.5
    sigma_1: float = 0.0013
    S_max: float = 24.0
    use_observer: bool = True
    use_nn: bool = True
    nn_nodes: int = 32
    nn_width: float = 2.0
    nn_seed: int = 1
    nn_scale_angle: float = 0.5
    nn_scale_rate: float = 1.0
    nn_scale_u: float = 24.0
    nominal: NominalModel = field(default_factory=NominalModel)

    def problems(self) -> List[str]:
        """Every invalid value, one message each (empty when all are valid)."""
        out = []
        positive = ["k1_pitch", "k1_yaw", "k2_pitch", "k2_yaw", "gamma", "F_pitch", "F_yaw",
                    "Gamma_w", "sigma_1", "S_max", "nn_width", "nn_scale_angle",
                    "nn_scale_rate", "nn_scale_u"]
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                out.append(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.nn_nodes, int) and self.nn_nodes >= 1):
            out.append(f"nn_nodes must be an integer >= 1, got {self.nn_nodes!r}")
        if isinstance(self.nn_nodes, int) and self.nn_nodes > NN_MAX_NODES:
            out.append(f"nn_nodes must be at most {NN_MAX_NODES}, got {self.nn_nodes!r}")
        if not (isinstance(self.nn_seed, int) and self.nn_seed >= 0):
            out.append(f"nn_seed must be an integer >= 0, got {self.nn_seed!r}")
        for f in fields(NominalModel):
            value = getattr(self.nominal, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                out.append(f"{f.name}_nom must be a finite number, got {value!r}")
        for name in ("Jp", "Jy", "g"):
            value = getattr(self.nominal, name)
            if isinstance(value, (int, float)) and math.isfinite(value) and value <= 0:
                out.append(f"{name}_nom must be > 0, got {value!r}")
        if not out:
            # P P^T + gamma I is positive definite for gamma > 0, but a tiny gamma with a
            # rank-deficient nominal P leaves it numerically singular; (34) inverts it.
            for theta in (0.0, math.pi / 2):
                cond = _condition_number(nominal_p(self.nominal, theta), self.gamma)
                if not cond < 1e12:
                    out.append(f"gamma = {self.gamma!r} with the nominal P leaves P P^T + gamma I "
                               f"numerically singular (condition number {cond:.3g} at theta = {theta:g} rad)")
                    break
        for name in ("Ma", "la", "Dp", "Dy"):
            value = getattr(self.nominal, name)
            if isinstance(value, (int, float)) and math.isfinite(value) and value < 0:
                out.append(f"{name}_nom must be >= 0, got {value!r}")
        return out


def _condition_number(p, gamma: float) -> float:
    """The 2-norm condition number of M = P P^T + gamma I (9), the ratio of its eigenvalues: the
    larger from the trace and the spread, the smaller as det(M) / larger with det(M) = det(P)^2 +
    gamma tr(P P^T) + gamma^2, which does not cancel when M is nearly singular (numpy's SVD
    resolves the small one only to ~1e-16 of the large one).  The C twin computes it in this order."""
    (p11, p12), (p21, p22) = p
    g11, g12, g22 = p11 * p11 + p12 * p12, p11 * p21 + p12 * p22, p21 * p21 + p22 * p22
    a, d = g11 + gamma, g22 + gamma
    det_p = p11 * p22 - p12 * p21
    det = det_p * det_p + gamma * (g11 + g22) + gamma * gamma
    largest = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) * (a - d) + g12 * g12)
    smallest = det / largest
    return largest / smallest if smallest > 0 else math.inf


class LawOutput(NamedTuple):
    """One sample of the law's outputs (pitch, yaw pairs)."""

    sat_u_pitch: float  # applied voltage sat(u) [V]
    sat_u_yaw: float
    u_pitch: float  # u before saturation [V]
    u_yaw: float
    e_pitch: float  # z1 = x1 - xd [rad]
    e_yaw: float
    xi_hat_pitch: float  # observer estimate of the lumped disturbance [rad/s^2]
    xi_hat_yaw: float
    nn_pitch: float  # NN term F^-1 W^T H [rad/s^2]
    nn_yaw: float




_new_output = tuple.__new__  # builds a LawOutput without NamedTuple's Python-level __new__
_PENDING = 16  # rank-one weight updates held before they are folded into the weights
_PACK_FEATURES = struct.Struct("20d").pack_into  # X and X*X into the feature buffer: one C call
_PACK_PAIR = struct.Struct("2d").pack_into  # one row of the right factor: one C call
_PAIR_BYTES = 16  # bytes of one row of the right factor (two float64)


def _input_scale(p: LawParameters) -> np.ndarray:
    """The divisors of X in (15): [angle]*2, [rate]*2, [angle]*2, [rate]*2, [u]*2 (rad, rad/s, V)."""
    return np.array([p.nn_scale_angle] * 2 + [p.nn_scale_rate] * 2 + [p.nn_scale_angle] * 2
                    + [p.nn_scale_rate] * 2 + [p.nn_scale_u] * 2)


class MatrixFormLaw:
    """The law in the paper's matrix notation, one numpy statement per equation.

    Same interface and outputs as :class:`AdaptiveNNLaw` (``step``, ``reset``,
    ``weights``), about ten times slower.  It is the readable statement of the
    law and the reference the tests hold the fast law to; it builds every
    matrix afresh each sample and keeps W_hat as a plain (q, 2) array.

    Parameters
    ----------
    params : LawParameters
        Design parameters; validated here (``ValueError`` listing every
        problem).
    """

    def __init__(self, params: LawParameters):
        problems = params.problems()
        if problems:
            raise ValueError("; ".join(problems))
        p = self.params = params
        self.k1 = np.diag([p.k1_pitch, p.k1_yaw])  # [1/s]
        self.k2 = np.diag([p.k2_pitch, p.k2_yaw])  # [1/s]
        self.F = np.diag([p.F_pitch, p.F_yaw])  # [1/s]
        self.F_inv = np.linalg.inv(self.F)
        self.centres = rbf_centres(p.nn_nodes, p.nn_seed)  # c_j, rows, scaled input space
        self.input_scale = _input_scale(p)
        self.reset()

    def reset(self) -> None:
        """Zero weights, observer unset (z3 takes the first x2), u = 0."""
        self.weights = np.zeros((self.params.nn_nodes, 2))  # W_hat, (q, 2)
        self.z3 = None  # observer state [rad/s]
        self.u_prev = np.zeros(2)  # u of the previous sample [V]

    def basis(self, X) -> np.ndarray:
        """H(X) of (13) for the raw (unscaled) NN input X of (15)."""
        X = np.asarray(X, dtype=float) / self.input_scale
        return np.exp(-np.sum((X - self.centres) ** 2, axis=1) / self.params.nn_width ** 2)

    def step(self, theta, phi, theta_dot, phi_dot,
             theta_ref, phi_ref, theta_ref_dot, phi_ref_dot,
             theta_ref_ddot, phi_ref_ddot, h: float) -> LawOutput:
        """Compute the control for this sample and advance the state by ``h`` [s]."""
        p, k1, k2, F, F_inv = self.params, self.k1, self.k2, self.F, self.F_inv
        x1, x2 = np.array([theta, phi], float), np.array([theta_dot, phi_dot], float)
        xd = np.array([theta_ref, phi_ref], float)
        xd_dot = np.array([theta_ref_dot, phi_ref_dot], float)
        xd_ddot = np.array([theta_ref_ddot, phi_ref_ddot], float)
        Q = np.array(nominal_q(p.nominal, theta, theta_dot, phi_dot))  # (6)
        P = np.array(nominal_p(p.nominal, theta))  # (7)
        if self.z3 is None:
            self.z3 = x2.copy()  # Xi_hat(0) = 0

        z1 = x1 - xd  # (29)
        alpha = -k1 @ z1 + xd_dot
        z2 = x2 - alpha
        alpha_dot = -k1 @ (x2 - xd_dot) + xd_ddot  # (29) differentiated, z1_dot = x2 - xd_dot
        H = self.basis(np.concatenate([x1, x2, xd, xd_dot, self.u_prev]))  # (13), (15)
        nn = F_inv @ self.weights.T @ H if p.use_nn else np.zeros(2)
        xi = F @ (x2 - self.z3) if p.use_observer else np.zeros(2)  # (18), read as in (20)
        M = P @ P.T + p.gamma * np.eye(2)  # (9)
        v = np.linalg.solve(M, -Q - nn + alpha_dot - z1 - k2 @ z2 - xi)  # (34)
        u = P.T @ v  # u = P^T v
        sat_u = np.clip(u, -p.S_max, p.S_max)  # (8)

        if p.use_nn:  # (35), explicit Euler
            self.weights = self.weights + h * p.Gamma_w * (np.outer(H, F_inv @ z2) - p.sigma_1 * self.weights)
        if p.use_observer:  # (19), explicit Euler
            self.z3 = self.z3 + h * (Q + M @ v + nn + xi)
        self.u_prev = u
        return LawOutput(*sat_u.tolist(), *u.tolist(), *z1.tolist(), *xi.tolist(), *nn.tolist())


class _Constants(NamedTuple):
    """What the law's step reads and never changes, fixed when the law is made
    (:attr:`AdaptiveNNLaw.constants`).  The step unpacks them under these names."""

    k1p: float  # k1 (pitch) of (29) [1/s]
    k1y: float  # k1 (yaw) [1/s]
    k2p: float  # k2 (pitch) of (34) [1/s]
    k2y: float  # k2 (yaw) [1/s]
    gamma: float  # gamma of (9) [-]
    f_p: float  # F (pitch) of (10), (18) [1/s]
    f_y: float  # F (yaw) [1/s]
    gamma_w: float  # Gamma_w of (35) [-]
    decay_rate: float  # Gamma_w sigma_1: the weights' decay rate in (35) [1/s]
    s_max: float  # S_max of (8) [V]
    use_nn: bool
    use_obs: bool
    jp: float  # J_p + M_a l_a^2 of the nominal model [kg m^2]
    jy0: float  # J_y of the nominal model (M_a l_a^2 cos^2 theta is added per step) [kg m^2]
    mal2: float  # M_a l_a^2 [kg m^2]
    mgl: float  # M_a g l_a [N m]
    dp: float  # D_p [N m s/rad]
    dy: float  # D_y [N m s/rad]
    p11: float  # the first row of P (7), constant [rad/(V s^2)]
    p12: float
    kyp: float  # K_yp [N m/V]
    kyy: float  # K_yy [N m/V]
    m11: float  # (P P^T + gamma I)_11 of (9), constant


class AdaptiveNNLaw:
    """The discrete-time controller the FMU runs.  Call :meth:`step` once per sample.

    The same law as :class:`MatrixFormLaw` (the module docstring maps every
    line of :meth:`step` to its equation), written for speed: the 2-vectors
    and 2 x 2 matrices of (29), (34), (19) as scalars, the RBF network of
    (13), (15) and the weight estimate as four numpy calls per sample into
    preallocated arrays.

    **The weight estimate in low-rank form.**  Each Euler step of (35)
    multiplies W_hat (q x 2) by the sigma-modification factor
    (1 - h Gamma_w sigma_1) and adds one rank-one term h Gamma_w H (F^-1 z2)^T.
    Doing that to a q x 2 array costs two or three numpy calls per sample;
    instead the law keeps ::

        W_hat = decay * (V + H_1 c_1^T + ... + H_K c_K^T) = decay * L R
        L = [V | H_1 ... H_K]            left factor,  q x (2 + _PENDING)
        R = [I_2; c_1^T; ...; c_K^T]     right factor, (2 + _PENDING) x 2

    so that ``F^-1 W_hat^T H = F^-1 decay R^T (L^T H)`` is two small products,
    and a step of (35) is one scalar product and one row of R: with
    decay' = (1 - h Gamma_w sigma_1) decay and c = h Gamma_w (F^-1 z2) / decay',
    decay' (V + ... + H c^T) is the Euler step of (35) from decay (V + ...).

    * ``_decay`` (decay): the product of the factors (1 - h Gamma_w sigma_1)
      since the weights were last renormalised.
    * ``_folded_weights`` (V, the first two columns of L): the part of
      W_hat / decay already folded in.
    * ``_pending_bases`` (H_1 .. H_K, the other columns of L): the basis
      vectors of the steps since the last fold; step k's ``np.exp`` writes
      straight into its column, ``_basis_slots[k]``.
    * ``_pending_coeffs`` (c_1 .. c_K, the rows of R under I_2), each written
      by one ``struct`` call.
    * ``_n_pending`` (K): rows of R in use; the rest are zero.

    Every ``_PENDING`` steps the pending terms are folded into V (one product)
    and cleared; when decay falls below 1e-150 it is multiplied into V.  The
    result equals :class:`MatrixFormLaw` to rounding; changing the order of
    these operations, or ``_PENDING``, changes the last bits of every result.

    Parameters
    ----------
    params : LawParameters
        Design parameters; validated here (``ValueError`` listing every
        problem).  They are read once: build a new law to change one.
    """

    def __init__(self, params: LawParameters):
        problems = params.problems()
        if problems:
            raise ValueError("; ".join(problems))
        self.params = p = params
        self.centres = rbf_centres(p.nn_nodes, p.nn_seed)
        scale = 1.0 / _input_scale(p)
        inv_b2 = 1.0 / (p.nn_width * p.nn_width)
        # -|s*X - c|^2 / b^2 = sum_i (2 c_i s_i X_i - s_i^2 X_i^2) / b^2 - |c|^2 / b^2, so the
        # exponents of all nodes are one matrix-vector product with features = [X, X*X, 1].
        self.basis_matrix = np.hstack([
            2.0 * inv_b2 * self.centres * scale,
            np.tile(-inv_b2 * scale * scale, (p.nn_nodes, 1)),
            -inv_b2 * np.einsum("ij,ij->i", self.centres, self.centres)[:, None],
        ])
        self._features = np.zeros(2 * NN_INPUTS + 1)  # [X, X*X, 1], rewritten in place each sample
        self._features[-1] = 1.0
        q = p.nn_nodes
        self._left_factor = np.zeros((q, 2 + _PENDING), order="F")  # L; columns contiguous
        self._right_factor = np.zeros((2 + _PENDING, 2))  # R; rows contiguous
        self._right_factor[0, 0] = self._right_factor[1, 1] = 1.0
        self._folded_weights = self._left_factor[:, :2]  # V (a view of L)
        self._pending_bases = self._left_factor[:, 2:]  # H_1 .. H_K (a view of L)
        self._pending_coeffs = self._right_factor[2:]  # c_1 .. c_K (a view of R)
        self._basis_slots = [self._left_factor[:, 2 + k] for k in range(_PENDING)]
        m = p.nominal
        mal2 = m.Ma * m.la * m.la
        # J_p + M_a l_a^2, the first row of P (7) and M_11 = (P P^T + gamma I)_11 do not depend on the state.
        jp = m.Jp + mal2
        p11, p12 = m.Kpp / jp, m.Kpy / jp
        self.constants = _Constants(
            k1p=p.k1_pitch, k1y=p.k1_yaw, k2p=p.k2_pitch, k2y=p.k2_yaw, gamma=p.gamma, f_p=p.F_pitch,
            f_y=p.F_yaw, gamma_w=p.Gamma_w, decay_rate=p.Gamma_w * p.sigma_1, s_max=p.S_max,
            use_nn=bool(p.use_nn), use_obs=bool(p.use_observer), jp=jp, jy0=m.Jy, mal2=mal2,
            mgl=m.Ma * m.g * m.la, dp=m.Dp, dy=m.Dy, p11=p11, p12=p12, kyp=m.Kyp, kyy=m.Kyy,
            m11=p11 * p11 + p12 * p12 + p.gamma)
        # The hot path unpacks a plain tuple of them (a NamedTuple would unpack through its
        # iterator), instead of ~40 attribute lookups; its targets are _Constants' field names.
        self._constants = tuple(self.constants)
        self._nn_arrays = (self.basis_matrix, self._features, self._left_factor, self._right_factor,
                           self._basis_slots)
        self.reset()

    def reset(self) -> None:
        """Return to the initial state: zero weights, observer unset, u = 0."""
        self.weights = np.zeros((self.params.nn_nodes, 2))
        self.z3 = [0.0, 0.0]  # observer state [rad/s]
        self.u_prev = [0.0, 0.0]  # u of the previous sample [V]
        self.steps = 0  # samples taken

    @property
    def weights(self) -> np.ndarray:
        """The NN weight estimate W_hat, shape (nn_nodes, 2) (a copy)."""
        return self._decay * (self._folded_weights + self._pending_bases @ self._pending_coeffs)

    @weights.setter
    def weights(self, value) -> None:
        value = np.array(value, dtype=float)
        if value.shape != self._folded_weights.shape:
            raise ValueError(f"{value.shape} weights given, the law has {self._folded_weights.shape}")
        self._folded_weights[:] = value
        self._pending_coeffs[:] = 0.0
        self._n_pending = 0
        self._decay = 1.0

    def _fold(self) -> None:
        """Add the pending rank-one terms into V and clear them."""
        self._folded_weights += self._pending_bases @ self._pending_coeffs
        self._pending_coeffs[:] = 0.0
        self._n_pending = 0

    def basis(self, x) -> np.ndarray:
        """Gaussian basis vector H(X) of (13) for the raw (unscaled) input X of (15) (10 values)."""
        x = [float(v) for v in x]
        return np.exp(self.basis_matrix @ np.array(x + [v * v for v in x] + [1.0]))

    def step(self, theta, phi, theta_dot, phi_dot,
             theta_ref, phi_ref, theta_ref_dot, phi_ref_dot,
             theta_ref_ddot, phi_ref_ddot, h: float) -> LawOutput:
        """Compute the control for this sample and advance the state by ``h`` [s]."""
        (k1p, k1y, k2p, k2y, gamma, f_p, f_y, gamma_w, decay_rate, s_max, use_nn, use_obs,
         jp, jy0, mal2, mgl, dp, dy, p11, p12, kyp, kyy, m11) = self._constants
        if self.steps == 0:
            self.z3 = [theta_dot, phi_dot]

        z1p, z1y = theta - theta_ref, phi - phi_ref  # (29)
        z2p = theta_dot - (-k1p * z1p + theta_ref_dot)
        z2y = phi_dot - (-k1y * z1y + phi_ref_dot)
        adot_p = -k1p * (theta_dot - theta_ref_dot) + theta_ref_ddot
        adot_y = -k1y * (phi_dot - phi_ref_dot) + phi_ref_ddot

        # Q (6) and P (7) with one sin and cos; nominal_q and nominal_p state the same.
        sn, cs = math.sin(theta), math.cos(theta)
        jy = jy0 + mal2 * cs * cs
        q1 = (-mgl * cs - dp * theta_dot - mal2 * phi_dot * phi_dot * sn * cs) / jp
        q2 = (-dy * phi_dot + 2.0 * mal2 * phi_dot * theta_dot * sn * cs) / jy
        p21, p22 = kyp / jy, kyy / jy
        m12 = p11 * p21 + p12 * p22  # M = P P^T + gamma I (9), m11 is constant
        m22 = p21 * p21 + p22 * p22 + gamma
        det = m11 * m22 - m12 * m12

        if use_nn:  # (15), (13), then F^-1 W_hat^T H = F^-1 decay R^T (L^T H)
            basis_matrix, features, left, right, basis_slots = self._nn_arrays
            u1p, u2p = self.u_prev
            n = self._n_pending
            _PACK_FEATURES(features, 0, theta, phi, theta_dot, phi_dot, theta_ref, phi_ref,
                           theta_ref_dot, phi_ref_dot, u1p, u2p,
                           theta * theta, phi * phi, theta_dot * theta_dot, phi_dot * phi_dot,
                           theta_ref * theta_ref, phi_ref * phi_ref, theta_ref_dot * theta_ref_dot,
                           phi_ref_dot * phi_ref_dot, u1p * u1p, u2p * u2p)
            # ndarray.dot, not np.dot: the method skips np.dot's __array_function__ dispatch
            # (0.2 us a call); the products are the same BLAS calls, bit for bit.
            basis = basis_slots[n]  # H is computed in place, in its column of L
            np.exp(basis_matrix.dot(features, out=basis), out=basis)
            j1, j2 = basis.dot(left).dot(right).tolist()  # W_hat^T H / decay
            decay = self._decay
            nn_p, nn_y = decay * j1 / f_p, decay * j2 / f_y
        else:
            nn_p = nn_y = 0.0

        if use_obs:  # Xi_hat = F (x2 - z3), (18) read as in (20)
            z3 = self.z3
            xi_p = f_p * (theta_dot - z3[0])
            xi_y = f_y * (phi_dot - z3[1])
        else:
            xi_p = xi_y = 0.0

        r1 = -q1 - nn_p + adot_p - z1p - k2p * z2p - xi_p  # the bracket of (34)
        r2 = -q2 - nn_y + adot_y - z1y - k2y * z2y - xi_y
        v1 = (m22 * r1 - m12 * r2) / det  # v = M^-1 r (34)
        v2 = (m11 * r2 - m12 * r1) / det
        u1 = p11 * v1 + p21 * v2  # u = P^T v
        u2 = p12 * v1 + p22 * v2
        # sat(u) (8), as saturate() but inline
        sat_u1 = s_max if u1 >= s_max else (-s_max if u1 <= -s_max else u1)
        sat_u2 = s_max if u2 >= s_max else (-s_max if u2 <= -s_max else u2)

        # Advance the adaptive states over [t_n, t_n + h] (explicit Euler).
        if use_nn:  # (35): W_hat <- (1 - h Gamma_w sigma_1) W_hat + h Gamma_w H (F^-1 z2)^T
            decay *= 1.0 - h * decay_rate
            if not decay > 1e-150:  # renormalise (also for a step so long that the factor is <= 0)
                basis_now = basis.copy()
                self._fold()
                self._folded_weights *= decay
                decay = 1.0
                n = 0
                basis_slots[0][:] = basis_now
            g = h * gamma_w / decay
            _PACK_PAIR(right, (2 + n) * _PAIR_BYTES, g * z2p / f_p, g * z2y / f_y)  # c_n
            self._decay = decay
            n += 1
            if n == _PENDING:
                self._fold()
            else:
                self._n_pending = n
        if use_obs:  # (19): z3_dot = Q + M v + F^-1 W_hat^T H + Xi_hat
            z3[0] += h * (q1 + m11 * v1 + m12 * v2 + nn_p + xi_p)
            z3[1] += h * (q2 + m12 * v1 + m22 * v2 + nn_y + xi_y)
        self.u_prev = [u1, u2]
        self.steps += 1
        return _new_output(LawOutput, (sat_u1, sat_u2, u1, u2, z1p, z1y, xi_p, xi_y, nn_p, nn_y))

    # State capture, for FMU state get/set and serialisation (JSON-friendly).
    def get_state(self) -> dict:
        """Everything the law's future depends on, as plain Python values.

        ``weights`` is V and ``weight_scale`` the decay, so W_hat =
        weight_scale * (weights + pending_h^T pending_c); stored as they are
        so that a restored law continues bit for bit.  :meth:`set_state` also
        reads a state without the pending terms (weights, z3, u_prev, steps).
        """
        k = self._n_pending
        return {"weights": self._folded_weights.tolist(), "weight_scale": self._decay,
                "pending_h": self._pending_bases[:, :k].T.tolist(), "pending_c": self._pending_coeffs[:k].tolist(),
                "z3": list(self.z3), "u_prev": list(self.u_prev), "steps": self.steps}

    def set_state(self, state: dict) -> None:
        """Restore a state produced by :meth:`get_state` (older states without
        the pending terms or the scale restore too: W_hat = weights)."""
        self.weights = state["weights"]  # checks the shape, clears the pending terms
        pending_h = np.array(state.get("pending_h", []), dtype=float).reshape(-1, self._folded_weights.shape[0])
        pending_c = np.array(state.get("pending_c", []), dtype=float).reshape(-1, 2)
        k = len(pending_h)
        if k != len(pending_c) or k >= _PENDING:
            raise ValueError("inconsistent pending weight updates in the state")
        self._pending_bases[:, :k] = pending_h.T
        self._pending_coeffs[:k] = pending_c
        self._n_pending = k
        self._decay = float(state.get("weight_scale", 1.0))
        self.z3 = [float(v) for v in state["z3"]]
        self.u_prev = [float(v) for v in state["u_prev"]]
        self.steps = int(state["steps"])
