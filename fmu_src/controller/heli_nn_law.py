"""Adaptive RBF neural-network control law with a disturbance observer.

The control law of Zhang, Yang, Zhao and Hong, "Adaptive Neural Network
Control of a 2-DOF Helicopter System with Input Saturation" (equation numbers
below are the paper's), as a plain discrete-time object: no FMI, no I/O.
The FMU adapter ``heli_controller_fmu`` is a thin shell around it.

Signals (SI units throughout):

* ``x1 = [theta, phi]`` pitch and yaw angle [rad]
* ``x2 = [theta_dot, phi_dot]`` angular rates [rad/s]
* ``xd, xd_dot, xd_ddot`` reference and its first two derivatives
  [rad, rad/s, rad/s^2]
* ``u`` the control before saturation, ``sat(u)`` the applied voltages [V]

The law, per axis pair, at each sample t_n:

* z1 = x1 - xd;  alpha = -k1 z1 + xd_dot                          (29)
* z2 = x2 - alpha;  alpha_dot = -k1 (x2 - xd_dot) + xd_ddot
* H = exp(-|X - c_j|^2 / b^2),  X = [x1, x2, xd, xd_dot, u]        (13), (15)
* v = (P P^T + gamma I)^-1 (-Q - F^-1 W^T H + alpha_dot - z1 - k2 z2 - Xi)  (34)
* u = P^T v;  applied input sat(u), clipped to +-S_max             (8)
* W_dot = Gamma_w (H (F^-1 z2)^T - sigma_1 W)                       (35)
* observer: Xi = F (x2 - z3),  z3_dot = Q + (P P^T + gamma I) v + F^-1 W^T H + Xi
                                                                    (18)-(19)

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
from dataclasses import dataclass, field, fields
from typing import List, NamedTuple

import numpy as np

from heli_nominal import NominalModel, nominal_p, nominal_q

__all__ = [
    "PRINTED",
    "NominalModel",
    "LawParameters",
    "LawOutput",
    "AdaptiveNNLaw",
    "nominal_q",
    "nominal_p",
    "rbf_centres",
    "saturate",
]

NN_INPUTS = 10  # X = [x1 (2), x2 (2), xd (2), xd_dot (2), u (2)]  (15)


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
    ``F_*``, ``Gamma_w``, ``sigma_1``) are the best-scoring design of
    ``scenarios/tuning/nn_robust.toml`` (worst steady RMS error over the
    nominal plant and nine within +-20 %) that also keeps every plant of
    ``scenarios/sweeps/robustness_defaults.toml`` bounded, rounded to three
    digits (scenarios/tuning/README.md); the
    paper's printed Section 4 values are in ``PRINTED`` and in
    ``scenarios/paper_case1.toml``.  ``S_max`` and the NN structure are the
    paper's (the structure is the reproduction's choice, the paper gives none).

    ``k1_*`` [1/s] and ``k2_*`` [1/s] are the diagonal gains of (29) and
    (34); ``gamma`` [-] regularises P P^T in (9); ``F_*`` [1/s] is the
    observer / NN scaling F of (10), (18); ``Gamma_w`` [-] the adaptation
    gain (Gamma_w I) of (35); ``sigma_1`` [-] its sigma-modification;
    ``S_max`` [V] the saturation bound of (8).
    """

    k1_pitch: float = 3.92
    k1_yaw: float = 3.92
    k2_pitch: float = 38.4
    k2_yaw: float = 38.4
    gamma: float = 0.00191
    F_pitch: float = 52.7
    F_yaw: float = 52.7
    Gamma_w: float = 17.9
    sigma_1: float = 0.0289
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
                (p11, p12), (p21, p22) = nominal_p(self.nominal, theta)
                m = np.array([[p11 * p11 + p12 * p12 + self.gamma, p11 * p21 + p12 * p22],
                              [p11 * p21 + p12 * p22, p21 * p21 + p22 * p22 + self.gamma]])
                cond = np.linalg.cond(m)
                if not cond < 1e12:
                    out.append(f"gamma = {self.gamma!r} with the nominal P leaves P P^T + gamma I "
                               f"numerically singular (condition number {cond:.3g} at theta = {theta:g} rad)")
                    break
        for name in ("Ma", "la", "Dp", "Dy"):
            value = getattr(self.nominal, name)
            if isinstance(value, (int, float)) and math.isfinite(value) and value < 0:
                out.append(f"{name}_nom must be >= 0, got {value!r}")
        return out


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
_PENDING = 16  # rank-one weight updates held before they are folded into V


class AdaptiveNNLaw:
    """The discrete-time controller.  Call :meth:`step` once per sample.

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
        self.params = params
        self.centres = rbf_centres(params.nn_nodes, params.nn_seed)
        p = params
        scale = np.array([1 / p.nn_scale_angle] * 2 + [1 / p.nn_scale_rate] * 2
                         + [1 / p.nn_scale_angle] * 2 + [1 / p.nn_scale_rate] * 2
                         + [1 / p.nn_scale_u] * 2)
        inv_b2 = 1.0 / (p.nn_width * p.nn_width)
        # -|s*X - c|^2 / b^2 = sum_i (2 c_i s_i X_i - s_i^2 X_i^2) / b^2 - |c|^2 / b^2, so the
        # exponent of every node is one matrix-vector product with [X, X^2, 1]: one numpy
        # call instead of five on the controller's hot path.
        self._basis_matrix = np.hstack([
            2.0 * inv_b2 * self.centres * scale,
            np.tile(-inv_b2 * scale * scale, (p.nn_nodes, 1)),
            -inv_b2 * np.einsum("ij,ij->i", self.centres, self.centres)[:, None],
        ])
        # W_hat is held as scale * (V + sum of the pending rank-one updates H_k c_k^T):
        # G = [V | H_1 ... H_K] (column-major) and J = [I; c_1 ... c_K], so that
        # W^T H = (H^T G) J is two small products per step, and the updates are
        # folded into V once every _PENDING steps (one product) instead of costing
        # two array operations each step.  The sigma-modification decay is the
        # scalar ``scale``.
        q = p.nn_nodes
        self._g = np.zeros((q, 2 + _PENDING), order="F")
        self._j = np.zeros((2 + _PENDING, 2))
        self._j[0, 0] = self._j[1, 1] = 1.0
        self._v = self._g[:, :2]
        self._gh, self._jc = self._g[:, 2:], self._j[2:]
        self._hcols = [self._g[:, 2 + k] for k in range(_PENDING)]
        self._jrows = [self._j[2 + k] for k in range(_PENDING)]
        m = p.nominal
        # The parameters are read once: the hot path unpacks this tuple instead of
        # ~40 attribute lookups.  Build a new law to change a parameter.
        self._constants = (p.k1_pitch, p.k1_yaw, p.k2_pitch, p.k2_yaw, p.gamma, p.F_pitch, p.F_yaw,
                           p.Gamma_w, p.Gamma_w * p.sigma_1, p.S_max, bool(p.use_nn),
                           bool(p.use_observer), m.Jp, m.Jy, m.Ma * m.la * m.la, m.Ma * m.g * m.la,
                           m.Dp, m.Dy, m.Kpp, m.Kpy, m.Kyp, m.Kyy)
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
        return self._scale * (self._v + self._gh @ self._jc)

    @weights.setter
    def weights(self, value) -> None:
        value = np.array(value, dtype=float)
        if value.shape != self._v.shape:
            raise ValueError(f"{value.shape} weights given, the law has {self._v.shape}")
        self._v[:] = value
        self._jc[:] = 0.0
        self._pending = 0
        self._scale = 1.0

    def _fold(self) -> None:
        """Add the pending rank-one updates into V."""
        self._v += self._gh @ self._jc
        self._jc[:] = 0.0
        self._pending = 0

    def basis(self, x) -> np.ndarray:
        """Gaussian basis vector H(X) of (13) for the raw (unscaled) input X (10 values)."""
        x = [float(v) for v in x]
        return np.exp(self._basis_matrix @ np.array(x + [v * v for v in x] + [1.0]))

    def step(self, theta, phi, theta_dot, phi_dot,
             theta_ref, phi_ref, theta_ref_dot, phi_ref_dot,
             theta_ref_ddot, phi_ref_ddot, h: float) -> LawOutput:
        """Compute the control for this sample and advance the state by ``h`` [s]."""
        (k1p, k1y, k2p, k2y, gamma, f_p, f_y, gamma_w, decay_rate, s_max, use_nn, use_obs,
         jp0, jy0, mal2, mgl, dp, dy, kpp, kpy, kyp, kyy) = self._constants
        if self.steps == 0:
            self.z3 = [theta_dot, phi_dot]

        z1p, z1y = theta - theta_ref, phi - phi_ref
        z2p = theta_dot - (-k1p * z1p + theta_ref_dot)
        z2y = phi_dot - (-k1y * z1y + phi_ref_dot)
        adot_p = -k1p * (theta_dot - theta_ref_dot) + theta_ref_ddot
        adot_y = -k1y * (phi_dot - phi_ref_dot) + phi_ref_ddot

        # Q (6) and P (7), inlined with one sin/cos on the hot path; nominal_q and
        # nominal_p state the same equations for readers and tests.
        sn, cs = math.sin(theta), math.cos(theta)
        jp = jp0 + mal2
        jy = jy0 + mal2 * cs * cs
        q1 = (-mgl * cs - dp * theta_dot - mal2 * phi_dot * phi_dot * sn * cs) / jp
        q2 = (-dy * phi_dot + 2.0 * mal2 * phi_dot * theta_dot * sn * cs) / jy
        p11, p12, p21, p22 = kpp / jp, kpy / jp, kyp / jy, kyy / jy
        # M = P P^T + gamma I (symmetric 2 x 2)
        m11 = p11 * p11 + p12 * p12 + gamma
        m12 = p11 * p21 + p12 * p22
        m22 = p21 * p21 + p22 * p22 + gamma
        det = m11 * m22 - m12 * m12

        if use_nn:
            u1p, u2p = self.u_prev
            x = [theta, phi, theta_dot, phi_dot, theta_ref, phi_ref, theta_ref_dot, phi_ref_dot, u1p, u2p]
            pending = self._pending
            hvec = np.exp(np.dot(self._basis_matrix, np.array(x + [v * v for v in x] + [1.0])),
                          out=self._hcols[pending])
            j1, j2 = np.dot(np.dot(hvec, self._g), self._j).tolist()  # W^T H / scale
            w_scale = self._scale
            nn_p, nn_y = w_scale * j1 / f_p, w_scale * j2 / f_y
        else:
            nn_p = nn_y = 0.0

        if use_obs:
            z3 = self.z3
            xi_p = f_p * (theta_dot - z3[0])
            xi_y = f_y * (phi_dot - z3[1])
        else:
            xi_p = xi_y = 0.0

        r1 = -q1 - nn_p + adot_p - z1p - k2p * z2p - xi_p
        r2 = -q2 - nn_y + adot_y - z1y - k2y * z2y - xi_y
        v1 = (m22 * r1 - m12 * r2) / det
        v2 = (m11 * r2 - m12 * r1) / det
        u1 = p11 * v1 + p21 * v2  # u = P^T v
        u2 = p12 * v1 + p22 * v2

        # Advance the adaptive states over [t_n, t_n + h] (explicit Euler).
        if use_nn:
            # W <- (1 - h Gamma_w sigma_1) W + h Gamma_w H (F^-1 z2)^T
            w_scale *= 1.0 - h * decay_rate
            if not w_scale > 1e-150:  # renormalise (also for a step so long that decay <= 0)
                h_now = hvec.copy()
                self._fold()
                self._v *= w_scale
                w_scale = 1.0
                pending = 0
                self._hcols[0][:] = h_now
            g = h * gamma_w / w_scale
            row = self._jrows[pending]  # the pending update H (F^-1 z2)^T / scale
            row[0] = g * z2p / f_p
            row[1] = g * z2y / f_y
            self._scale = w_scale
            self._pending = pending + 1
            if self._pending == _PENDING:
                self._fold()
        if use_obs:
            # z3_dot = Q + M v + F^-1 W^T H + Xi   (19)
            z3[0] += h * (q1 + m11 * v1 + m12 * v2 + nn_p + xi_p)
            z3[1] += h * (q2 + m12 * v1 + m22 * v2 + nn_y + xi_y)
        self.u_prev = [u1, u2]
        self.steps += 1

        s = s_max
        return _new_output(LawOutput, (saturate(u1, s), saturate(u2, s), u1, u2, z1p, z1y,
                                       xi_p, xi_y, nn_p, nn_y))

    # State capture, for FMU state get/set and serialisation (JSON-friendly).
    def get_state(self) -> dict:
        """Everything the law's future depends on, as plain Python values."""
        # The weights' scale factor is stored as is, so a restored law continues bit
        # for bit; W_hat = weight_scale * weights.
        k = self._pending
        return {"weights": self._v.tolist(), "weight_scale": self._scale,
                "pending_h": self._gh[:, :k].T.tolist(), "pending_c": self._jc[:k].tolist(),
                "z3": list(self.z3), "u_prev": list(self.u_prev), "steps": self.steps}

    def set_state(self, state: dict) -> None:
        """Restore a state produced by :meth:`get_state`."""
        self.weights = state["weights"]  # checks the shape, clears the pending updates
        pending_h = np.array(state.get("pending_h", []), dtype=float).reshape(-1, self._v.shape[0])
        pending_c = np.array(state.get("pending_c", []), dtype=float).reshape(-1, 2)
        k = len(pending_h)
        if k != len(pending_c) or k >= _PENDING:
            raise ValueError("inconsistent pending weight updates in the state")
        self._gh[:, :k] = pending_h.T
        self._jc[:k] = pending_c
        self._pending = k
        self._scale = float(state.get("weight_scale", 1.0))
        self.z3 = [float(v) for v in state["z3"]]
        self.u_prev = [float(v) for v in state["u_prev"]]
        self.steps = int(state["steps"])
