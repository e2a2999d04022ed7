"""LQR with integral action: the baseline a Quanser lab would run.

Designed on the linearisation of eqs (1)-(2) at theta = 0 with zero rates,
from the controller's own nominal parameters, when the law is created:

* state  e = [theta - theta_d, phi - phi_d, theta_dot - theta_d_dot,
  phi_dot - phi_d_dot, int(theta - theta_d), int(phi - phi_d)];
* model  de/dt = A e + B du, with A = [[0, I, 0], [0, -diag(Dp/Jp', Dy/Jy'), 0],
  [I, 0, 0]] and B = [0; P(0); 0] (Jp' = Jp + Ma la^2, Jy' = Jy + Ma la^2);
  gravity (the only state-independent term) is cancelled by feed-forward;
* weights Q = diag(q_angle, q_angle, q_rate, q_rate, q_int, q_int),
  R = r I (defaults by Bryson's rule: 1 deg of angle error, 0.2 rad/s of rate
  error, 0.01 rad s of integrated error and 24 V each cost as much as the
  others); K = R^-1 B^T X with X the stabilising solution of the continuous
  algebraic Riccati equation, by the matrix sign function of the Hamiltonian
  (:func:`care_sign`, scalar arithmetic in the order of the C twin's
  ``fmu_src/c_laws/heli_lqri_law.c``, so that both twins get the same gain to
  the last bit; :func:`care`, the Hamiltonian's stable eigenvectors, is the
  same solution by another route, and the tests hold the two together);
* control  u = u_ff(theta) - K e, u_ff = P(theta)^-1 [Ma g la cos(theta)/Jp'', 0]
  (Jp'' at the current theta), applied as sat(u) with S_max;
* anti-windup: the integrators are frozen while either input saturates
  (conditional integration); they integrate by explicit Euler otherwise.

No FMI import here (the adapters are ``heli_lqri_fmu``, FMI 2.0, and ``heli_lqri_fmu3``, FMI 3.0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import List, NamedTuple

import numpy as np

from heli_nominal import NominalModel as Nominal, nominal_p

__all__ = ["LQRIParameters", "LQRILaw", "care", "care_sign", "design", "Nominal"]


# Bryson's rule: 1 deg of angle error, 0.2 rad/s of rate error, 0.01 rad s of
# integrated error, 24 V of input.
BRYSON = dict(q_angle=1.0 / math.radians(1.0) ** 2, q_rate=1.0 / 0.2 ** 2, q_int=1.0 / 0.01 ** 2, r=1.0 / 24.0 ** 2)


@dataclass
class LQRIParameters:
    """Weights and saturation; see the module docstring.

    ``q_angle`` [1/rad^2], ``q_rate`` [s^2/rad^2], ``q_int`` [1/(rad^2 s^2)],
    ``r`` [1/V^2], ``S_max`` [V].  The default weights are the best design of
    ``scenarios/tuning/lqri_rig.toml`` (the same scenarios, rig-like plants,
    objective and budget as the NN controller's tuning), rounded to three
    digits, with r = 1/(24 V)^2 held fixed (only the ratios Q/r matter); the
    weights tuned on ideal plants are ``scenarios/ideal_tuned_lqri.toml``;
    ``BRYSON`` holds Bryson's-rule weights.
    """

    q_angle: float = 11.6
    q_rate: float = 0.000106
    q_int: float = 8600.0
    r: float = 0.001736
    S_max: float = 24.0
    nominal: Nominal = field(default_factory=Nominal)

    def problems(self) -> List[str]:
        out = []
        for name in ("q_angle", "q_rate", "q_int", "r", "S_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                out.append(f"{name} must be a finite number > 0, got {v!r}")
        for f in fields(Nominal):
            v = getattr(self.nominal, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                out.append(f"{f.name}_nom must be a finite number, got {v!r}")
        if not out:
            m = self.nominal
            if not (m.Jp > 0 and m.Jy > 0 and m.g > 0):
                out.append("Jp_nom, Jy_nom and g_nom must be > 0")
            p0 = _p(m, 0.0)
            if abs(np.linalg.det(p0)) < 1e-14:
                out.append("the nominal input matrix P(0) is singular: the design needs both motors to act")
        return out


def _p(m: Nominal, theta: float) -> np.ndarray:
    return np.array(nominal_p(m, theta))


def care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Stabilising solution X of A^T X + X A - X B R^-1 B^T X + Q = 0."""
    n = a.shape[0]
    g = b @ np.linalg.solve(r, b.T)
    ham = np.block([[a, -g], [-q, -a.T]])
    w, v = np.linalg.eig(ham)
    stable = v[:, w.real < 0]
    if stable.shape[1] != n:
        raise ValueError("the Riccati equation has no stabilising solution (not stabilisable)")
    x = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return 0.5 * (x + x.T)


def _invert(a: List[float], n: int) -> bool:
    """Invert the n x n row-major ``a`` in place by Gauss-Jordan with partial
    pivoting (the C twin's ``invert``, operation for operation); False when singular."""
    inv = [1.0 if i == j else 0.0 for i in range(n) for j in range(n)]
    for k in range(n):
        pivot, best = k, abs(a[k * n + k])
        for i in range(k + 1, n):
            if abs(a[i * n + k]) > best:
                pivot, best = i, abs(a[i * n + k])
        if not best > 0.0:
            return False
        if pivot != k:
            for j in range(n):
                a[k * n + j], a[pivot * n + j] = a[pivot * n + j], a[k * n + j]
                inv[k * n + j], inv[pivot * n + j] = inv[pivot * n + j], inv[k * n + j]
        f = 1.0 / a[k * n + k]
        for j in range(n):
            a[k * n + j] *= f
            inv[k * n + j] *= f
        for i in range(n):
            g = a[i * n + k]
            if i == k or g == 0.0:
                continue
            for j in range(n):
                a[i * n + j] -= g * a[k * n + j]
                inv[i * n + j] -= g * inv[k * n + j]
    a[:] = inv
    return True


def _det_scale(a: List[float], n: int) -> float:
    """|det a|^(1/n) by LU with partial pivoting (the C twin's ``det_scale``)."""
    lu, log_det = list(a), 0.0
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(lu[i * n + k]) > abs(lu[pivot * n + k]):
                pivot = i
        if lu[pivot * n + k] == 0.0:
            return 1.0
        if pivot != k:
            for j in range(n):
                lu[k * n + j], lu[pivot * n + j] = lu[pivot * n + j], lu[k * n + j]
        log_det += math.log(abs(lu[k * n + k]))
        for i in range(k + 1, n):
            f = lu[i * n + k] / lu[k * n + k]
            for j in range(k, n):
                lu[i * n + j] -= f * lu[k * n + j]
    return math.exp(log_det / n)


def care_sign(a, g, q) -> List[List[float]]:
    """Stabilising solution X of A^T X + X A - X G X + Q = 0 (G = B R^-1 B^T)
    by the matrix sign function W = sign(H) of the Hamiltonian
    H = [[A, -G], [-Q, -A^T]] (Newton's iteration with determinant scaling):
    W + I vanishes on the stable subspace [I; X], so X solves
    [W12; W22 + I] X = -[W11 + I; W21], here by its normal equations.

    ``a``, ``g``, ``q``: n x n nested lists.  Scalar arithmetic in the C twin's
    order, so that both compute the same bits.  ValueError when the iteration
    does not converge or X is not finite."""
    n = len(a)
    n2 = 2 * n
    z = [0.0] * (n2 * n2)
    for i in range(n):
        for j in range(n):
            z[i * n2 + j] = a[i][j]
            z[i * n2 + n + j] = -g[i][j]
            z[(n + i) * n2 + j] = -q[i][j]
            z[(n + i) * n2 + n + j] = -a[j][i]
    _sign(z, n2)
    return _riccati_from_sign(z, n)


def _sign(z: List[float], n2: int) -> None:
    """Replace the n2 x n2 row-major ``z`` by its matrix sign function (Newton's
    iteration with determinant scaling, the C twin's loop); ValueError when it does not converge."""
    converged, previous = False, math.inf
    for _ in range(100):
        c = _det_scale(z, n2)
        zi = list(z)
        if not _invert(zi, n2):
            break
        change = size = 0.0
        for i in range(n2 * n2):
            nxt = 0.5 * (z[i] / c + c * zi[i])
            change += abs(nxt - z[i])
            size += abs(nxt)
            z[i] = nxt
        # Converged at 1e-13, or once the change, already small, stops falling: an ill-conditioned
        # Hamiltonian leaves rounding noise above 1e-13 that no further step removes.
        converged = change <= 1e-13 * size or (change <= 1e-8 * size and change >= previous)
        if converged:
            break
        previous = change
    if not converged:
        raise ValueError("the Riccati equation has no stabilising solution (not stabilisable)")


def _riccati_from_sign(z: List[float], n: int) -> List[List[float]]:
    """X from W = sign(H) (``z``, 2n x 2n row-major): the normal equations of
    [W12; W22 + I] X = -[W11 + I; W21], solved and symmetrised as the C twin does."""
    n2 = 2 * n
    lhs, rhs = [0.0] * (n * n), [0.0] * (n * n)
    for i in range(n):
        for j in range(n):
            left = right = 0.0
            for k in range(n):
                w12_ki, w22i_ki = z[k * n2 + n + i], z[(n + k) * n2 + n + i] + (1.0 if k == i else 0.0)
                w12_kj, w22i_kj = z[k * n2 + n + j], z[(n + k) * n2 + n + j] + (1.0 if k == j else 0.0)
                left += w12_ki * w12_kj + w22i_ki * w22i_kj
                right -= w12_ki * ((1.0 if k == j else 0.0) + z[k * n2 + j]) + w22i_ki * z[(n + k) * n2 + j]
            lhs[i * n + j], rhs[i * n + j] = left, right
    if not _invert(lhs, n):
        raise ValueError("the Riccati equation has no stabilising solution (not stabilisable)")
    x = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += lhs[i * n + k] * rhs[k * n + j]
            x[i][j] = s
    for i in range(n):
        for j in range(i):
            x[i][j] = x[j][i] = 0.5 * (x[i][j] + x[j][i])
    if not all(math.isfinite(v) for row in x for v in row):
        raise ValueError("the Riccati equation has no stabilising solution (not stabilisable)")
    return x


def design(params: LQRIParameters) -> np.ndarray:
    """The gain K (2 x 6) for the linearisation at theta = 0."""
    m = params.nominal
    mal2 = m.Ma * m.la * m.la
    a = np.zeros((6, 6))
    a[0, 2] = a[1, 3] = 1.0
    a[2, 2] = -m.Dp / (m.Jp + mal2)
    a[3, 3] = -m.Dy / (m.Jy + mal2)
    a[4, 0] = a[5, 1] = 1.0
    b = np.zeros((6, 2))
    b[2:4] = _p(m, 0.0)
    q = np.diag([params.q_angle] * 2 + [params.q_rate] * 2 + [params.q_int] * 2)
    r = params.r
    bl = b.tolist()
    g = [[(bl[i][0] * bl[j][0] + bl[i][1] * bl[j][1]) / r for j in range(6)] for i in range(6)]  # B R^-1 B^T
    x = care_sign(a.tolist(), g, q.tolist())
    # K = R^-1 B^T X, each entry summed in the C twin's order
    return np.array([[sum_in_order(bl[k][i] * x[k][j] for k in range(6)) / r for j in range(6)] for i in range(2)])


def sum_in_order(terms) -> float:
    """Left-to-right sum from 0.0 (as a C loop ``s += term`` adds)."""
    s = 0.0
    for t in terms:
        s += t
    return s


class LQRIOutput(NamedTuple):
    sat_u_pitch: float
    sat_u_yaw: float
    u_pitch: float
    u_yaw: float
    e_pitch: float
    e_yaw: float


class LQRILaw:
    """Discrete-time LQR+I at the communication step (same call as the NN law)."""

    def __init__(self, params: LQRIParameters):
        problems = params.problems()
        if problems:
            raise ValueError("; ".join(problems))
        self.params = params
        self.gain = design(params)
        self._k = self.gain.tolist()
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0]  # [rad s]

    def step(self, theta, phi, theta_dot, phi_dot, theta_ref, phi_ref, theta_ref_dot, phi_ref_dot,
             theta_ref_ddot, phi_ref_ddot, h: float) -> LQRIOutput:
        m = self.params.nominal
        e = [theta - theta_ref, phi - phi_ref, theta_dot - theta_ref_dot, phi_dot - phi_ref_dot,
             self.integral[0], self.integral[1]]
        # gravity feed-forward: P(theta) u_ff = [Ma g la cos(theta) / Jp'', 0]
        (p11, p12), (p21, p22) = _p(m, theta).tolist()
        det = p11 * p22 - p12 * p21
        grav = m.Ma * m.g * m.la * math.cos(theta) / (m.Jp + m.Ma * m.la * m.la)
        uff1, uff2 = p22 * grav / det, -p21 * grav / det
        k1, k2 = self._k
        u1 = uff1 - sum(k * x for k, x in zip(k1, e))
        u2 = uff2 - sum(k * x for k, x in zip(k2, e))
        s = self.params.S_max
        saturated = abs(u1) >= s or abs(u2) >= s
        if not saturated:  # conditional integration (anti-windup)
            self.integral[0] += h * e[0]
            self.integral[1] += h * e[1]
        return LQRIOutput(max(-s, min(s, u1)), max(-s, min(s, u2)), u1, u2, e[0], e[1])

    def get_state(self) -> dict:
        return {"integral": list(self.integral)}

    def set_state(self, state: dict) -> None:
        self.integral = [float(v) for v in state["integral"]]
