"""The fit: output error with multiple shooting, and what the log does not hold.

The log is cut into segments (2 s by default); each segment is simulated from
an initial state of its own (four more unknowns per segment), so an
open-loop-unstable pitch cannot run away over the log, and the simulated
angles are compared with the measured ones sample by sample (output error:
the noise and the quantisation stay in the residual instead of entering a
regressor, as they do in an equation-error fit).  The last part of each log is
held back and only simulated (its initial states estimated, the parameters
not) for the validation fit figure.

Starting values come from an equation-error regression on smoothed
derivatives (biased by the noise, good enough to start from); the lag from
the best of a grid.  The Jacobian is formed by finite differences of the
batched simulator: one simulation of all segments for every free parameter,
and four for all segments' initial states together (each segment's state
touches only its own rows).

Uncertainty, two ways: the Jacobian (Gauss-Newton) standard errors, which
assume white residuals, and a bootstrap over segments (segments drawn with
replacement, each replicate solved to first order from the per-segment
gradients and curvatures at the optimum), which keeps the correlation of the
residuals within a segment (quantisation error is not white).  A direction in
parameter space that the bootstrap spreads by more than ``weak`` (5 %) is one
the log does not determine: identification refuses and names what to fix.

Numbers only: no files, no plots.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from .logs import Log
from .model import G, PARAMETERS, PITCH_GROUP, POSITIVE, YAW_GROUP, Rig, lag_states, simulate

__all__ = ["FitOptions", "Identification", "identify", "fit_percent", "FIX_ADVICE"]

_IDX = {n: i for i, n in enumerate(PARAMETERS)}
SIGNED = ("Kpy", "Kyp")  # the cross-couplings may have either sign (Table 1's Kyp is negative)
TAU_UNIT = 0.01  # [s] the lag's unit in the optimiser and in the sensitivity analysis
FIX_ADVICE = {
    "pitch": "fix the mass and the centre-of-mass distance, weighed and measured (--fix Ma=KG --fix la=M)",
    "yaw": "fix the yaw inertia or a yaw thrust constant measured on a scale (--fix Jy=KGM2 or --fix Kyy=NM_PER_V)",
    "both": "fix Ma and la (weighed and measured) and one yaw quantity (--fix Jy=... or --fix Kyy=...)",
}
# A neutral reference plant: only the starting point of the map from ratios to parameters, and a tie-break
# along directions the log does not hold (which are refused, never reported).
_REFERENCE = {"Jp": 0.05, "Jy": 0.05, "Ma": 1.0, "la": 0.1, "Dp": 0.1, "Dy": 0.1, "Kpp": 0.1, "Kpy": 0.01,
              "Kyp": 0.01, "Kyy": 0.1, "thrust_time_constant": 0.03}


@dataclass
class FitOptions:
    """Settings of :func:`identify`.

    Attributes
    ----------
    segment : float
        Length of a shooting segment [s].
    validation : float
        Share of each log held back for validation (its end).
    fit_rate : float
        Rate of the residual samples [Hz]: the simulation runs at the log's rate, the comparison at most this.
    warmup : float
        Voltage history before each segment that sets its lagged voltages [s].
    max_nfev : int
        Most residual evaluations of the optimiser.
    bootstrap : int
        Bootstrap replicates over segments.
    weak : float
        Relative spread (1 sigma, bootstrap) beyond which a parameter direction counts as not determined.
    seed : int
        Seed of the bootstrap draws.
    """

    segment: float = 2.0
    validation: float = 0.2
    fit_rate: float = 200.0
    warmup: float = 1.0
    max_nfev: int = 40
    bootstrap: int = 1000
    weak: float = 0.05
    seed: int = 0


@dataclass
class Segments:
    """Segments of one or more logs, padded to one length for the batched simulator."""

    v: np.ndarray  # (K, S, 2) voltages [V]
    dt: np.ndarray  # (K, S) intervals [s] (0 past a short segment's end)
    d: Optional[np.ndarray]  # (K, S, 2) known disturbance [rad/s^2] or None
    y: np.ndarray  # (K + 1, S, 2) measured angles [rad], quantisation bias removed
    mask: np.ndarray  # (K + 1, S) samples compared
    hv: np.ndarray  # (W, S, 2) voltages before each segment [V]
    hdt: np.ndarray  # (W, S) their intervals [s]
    hve: np.ndarray  # (S, 2) the clipped voltage at the history's start [V] (taken as settled)
    x0: np.ndarray  # (S, 4) initial states from the smoothed log
    log: np.ndarray  # (S,) index of each segment's log
    t: np.ndarray  # (K + 1, S) sample times [s]

    @property
    def n(self) -> int:
        return self.v.shape[1]


@dataclass
class Identification:
    """What :func:`identify` found.  Parameters in SI units (``PARAMETERS``)."""

    free: List[str]
    fixed: Dict[str, float]
    estimate: Dict[str, float]
    se_jacobian: Dict[str, float]
    se_bootstrap: Dict[str, float]
    interval: Dict[str, Tuple[float, float]]
    correlation: Dict[str, Dict[str, float]]
    warnings: List[str]
    fit_estimation: Dict[str, Dict[str, float]]
    fit_validation: Dict[str, Dict[str, float]]
    residual_rms: Dict[str, float]
    noise_floor: Dict[str, float]
    spectrum: List[Dict[str, object]]
    timings: Dict[str, float]
    nfev: int
    segments: Dict[str, int]
    traces: List[Dict[str, np.ndarray]] = field(default_factory=list)
    start: Dict[str, float] = field(default_factory=dict)


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB's ``compare`` fit [%]: 100 (1 - ||y - yhat|| / ||y - mean(y)||)."""
    y, yhat = np.asarray(y, float), np.asarray(yhat, float)
    den = np.linalg.norm(y - y.mean())
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den)) if den > 0 else float("nan")


# ---- segments -------------------------------------------------------------------------------------------------
def _smooth(log: Log, dt: float):
    """Savitzky-Golay angle, rate and acceleration of a log (as if evenly sampled at ``dt``)."""
    from scipy.signal import savgol_filter
    n = len(log.time)
    window = max(7, int(round(0.1 / dt)) | 1)
    window = min(window, (n - 1) | 1 if n % 2 == 0 else n)
    if window <= 3:
        return log.y.copy(), np.zeros_like(log.y), np.zeros_like(log.y)
    y = savgol_filter(log.y, window, 3, axis=0)
    yd = savgol_filter(log.y, window, 3, deriv=1, delta=dt, axis=0)
    ydd = savgol_filter(log.y, window, 3, deriv=2, delta=dt, axis=0)
    return y, yd, ydd


def _bias(rig: Rig) -> np.ndarray:
    """Half an encoder count per axis [rad]: an encoder floors the angle to a count, so the measured angle is
    on average that much low."""
    return np.array([math.pi / c if c else 0.0 for c in (rig.counts_pitch, rig.counts_yaw)])


def _cut(logs: Sequence[Log], rig: Rig, opts: FitOptions, part: str) -> Segments:
    """The estimation (``part="estimation"``) or validation segments of every log."""
    pieces = []  # (log index, first sample, number of intervals)
    rates = []
    for j, log in enumerate(logs):
        dt = float(np.median(np.diff(log.time)))
        rates.append(dt)
        n = len(log.time)
        L = max(4, int(round(opts.segment / dt)))
        W = int(round(opts.warmup / dt))
        split = int(round((1.0 - opts.validation) * (n - 1)))
        lo, hi = (min(W, split), split) if part == "estimation" else (split, n - 1)
        starts = list(range(lo, hi - L // 2, L))
        for s0 in starts:
            pieces.append((j, s0, min(L, hi - s0)))
    if not pieces:
        return None
    K = max(p[2] for p in pieces)
    W = max(int(round(opts.warmup / r)) for r in rates)
    S = len(pieces)
    v = np.zeros((K, S, 2))
    dts = np.zeros((K, S))
    y = np.zeros((K + 1, S, 2))
    mask = np.zeros((K + 1, S), bool)
    t = np.zeros((K + 1, S))
    hv = np.zeros((W, S, 2))
    hdt = np.zeros((W, S))
    hve = np.zeros((S, 2))
    x0 = np.zeros((S, 4))
    logi = np.zeros(S, int)
    any_d = any(log.d is not None for log in logs)
    d = np.zeros((K, S, 2)) if any_d else None
    bias = _bias(rig)
    smooth = [_smooth(log, r) for log, r in zip(logs, rates)]
    for s, (j, s0, k) in enumerate(pieces):
        log = logs[j]
        steps = np.diff(log.time)
        v[:k, s] = log.u[s0:s0 + k]
        dts[:k, s] = steps[s0:s0 + k]
        y[:k + 1, s] = log.y[s0:s0 + k + 1] + bias
        y[k + 1:, s] = y[k, s]
        t[:k + 1, s] = log.time[s0:s0 + k + 1]
        t[k + 1:, s] = t[k, s]
        stride = max(1, int(round(1.0 / (opts.fit_rate * rates[j]))))
        mask[1:k + 1:stride, s] = True  # sample 0 is the initial state's, fitted exactly by it
        if d is not None and log.d is not None:
            d[:k, s] = log.d[s0:s0 + k]
        h0 = max(0, s0 - W)
        m = s0 - h0
        hv[W - m:, s] = log.u[h0:s0]
        hdt[W - m:, s] = steps[h0:s0]
        hve[s] = np.clip(log.u[h0], -rig.v_max, rig.v_max)
        ys, yds, _ = smooth[j]
        x0[s] = [ys[s0, 0] + bias[0], ys[s0, 1] + bias[1], yds[s0, 0], yds[s0, 1]]
        logi[s] = j
    return Segments(v, dts, d, y, mask, hv, hdt, hve, x0, logi, t)


# ---- starting values ------------------------------------------------------------------------------------------
def _lagged(u: np.ndarray, dt: float, tau: float, v_max: float) -> np.ndarray:
    from scipy.signal import lfilter
    uc = np.clip(u, -v_max, v_max)
    if tau <= 0:
        return uc
    a = math.exp(-dt / tau)
    out = lfilter([0.0, 1.0 - a], [1.0, -a], uc, axis=0, zi=np.array([[a * uc[0, 0], a * uc[0, 1]]]))[0]
    out[0] = uc[0]
    return out


def _regress(logs: Sequence[Log], rig: Rig, opts: FitOptions, tau: float):
    """Equation-error least squares of the ratios of (1)-(2) for one lag:
    pitch theta'' = a1 Vp + a2 Vy - a3 cos - a4 theta' - a5 phi'^2 s c and yaw
    phi'' = b1 Vp + b2 Vy - b3 phi' + b4 2 phi' theta' s c, with the yaw inertia Jy + Ma la^2 cos^2 taken at
    theta = 0 (with phi'' c^2 as a regressor the fit would find b4 = -1: phi'' explaining itself).
    Returns (ratios, relative standard errors, normalised residual)."""
    rows_p, rows_y, tp, ty = [], [], [], []
    for log in logs:
        n = len(log.time)
        dt = float(np.median(np.diff(log.time)))
        end = int(round((1.0 - opts.validation) * (n - 1)))
        y, yd, ydd = _smooth(log, dt)
        ve = _lagged(log.u, dt, tau, rig.v_max)
        # the smoothed derivatives look back and ahead by half a window: the voltage too
        from scipy.signal import savgol_filter
        window = max(7, int(round(0.1 / dt)) | 1)
        if window < n:
            ve = savgol_filter(ve, window, 3, axis=0)
        th, thd, phd, thdd, phdd = y[:end, 0], yd[:end, 0], yd[:end, 1], ydd[:end, 0], ydd[:end, 1]
        s, c = np.sin(th), np.cos(th)
        keep = np.ones(end, bool)
        keep[:window] = False
        if rig.has_stops:
            keep &= (th > rig.pitch_min + 0.03) & (th < rig.pitch_max - 0.03)
        dist = log.d[:end] if log.d is not None else np.zeros((end, 2))
        rows_p.append(np.stack([ve[:end, 0], ve[:end, 1], -c, -thd, -phd * phd * s * c], 1)[keep])
        tp.append((thdd - dist[:, 0])[keep])
        rows_y.append(np.stack([ve[:end, 0], ve[:end, 1], -phd, 2 * phd * thd * s * c], 1)[keep])
        ty.append((phdd - dist[:, 1])[keep])
    out, rel, res = [], [], 0.0
    for A, b in ((np.vstack(rows_p), np.concatenate(tp)), (np.vstack(rows_y), np.concatenate(ty))):
        if len(b) < 10 * A.shape[1]:
            raise InputError(["the logs keep too few samples between the stops for a starting estimate"])
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        r = b - A @ coef
        sigma2 = r @ r / max(1, len(b) - A.shape[1])
        cov = sigma2 * np.linalg.pinv(A.T @ A)
        out.append(coef)
        rel.append(np.sqrt(np.diag(cov)) / np.maximum(np.abs(coef), 1e-300))
        res += float(r @ r / max(b @ b, 1e-300))
    return np.concatenate(out), np.concatenate(rel), res


def _ratios(p: Dict[str, float]) -> np.ndarray:
    mal2 = p["Ma"] * p["la"] ** 2
    ip = p["Jp"] + mal2
    iy = p["Jy"] + mal2  # the yaw inertia at theta = 0, as the regression takes it
    return np.array([p["Kpp"] / ip, p["Kpy"] / ip, p["Ma"] * G * p["la"] / ip, p["Dp"] / ip, mal2 / ip,
                     p["Kyp"] / iy, p["Kyy"] / iy, p["Dy"] / iy, mal2 / iy])


def _starting_values(logs, rig, opts, fixed: Dict[str, float]) -> Dict[str, float]:
    """Physical starting values: the regression's ratios mapped onto the free parameters (a small least-squares
    problem; the fixed values set the scales)."""
    from scipy.optimize import least_squares
    taus = [fixed["thrust_time_constant"]] if "thrust_time_constant" in fixed else \
        [0.0, 0.01, 0.02, 0.03, 0.045, 0.06, 0.08, 0.1, 0.13, 0.16]
    best = min((_regress(logs, rig, opts, tau) + (tau,) for tau in taus), key=lambda r: r[2])
    ratios, rel, _, tau = best
    sign = np.array([1, 0, 1, 1, 1, 0, 1, 1, 1], bool)  # ratios that are positive on any rig (logs below)
    free = [n for n in PARAMETERS[:10] if n not in fixed]
    ref = {**_REFERENCE, **fixed}
    weights = 1.0 / np.clip(rel, 0.02, 1.0)
    use = ~sign | (ratios > 0)
    scale = np.abs(ratios).copy()
    scale[1] = max(scale[1], 0.05 * abs(ratios[0]))  # a cross-coupling near zero: absolute, not relative error
    scale[5] = max(scale[5], 0.05 * abs(ratios[6]))

    def unpack(z):
        q = dict(ref)
        for name, zi in zip(free, z):
            q[name] = ref[name] * math.exp(zi) if name in POSITIVE else ref[name] * zi
        return q

    def resid(z):
        r = _ratios(unpack(z))
        e = np.where(sign, np.log(np.maximum(np.abs(r), 1e-300)) - np.log(np.maximum(np.abs(ratios), 1e-300)),
                     (r - ratios) / scale)
        return np.concatenate([(weights * e)[use], 1e-3 * np.asarray(z)])

    z0 = [0.0 if n in POSITIVE else 1.0 for n in free]
    z = least_squares(resid, z0, method="lm", max_nfev=2000).x if free else []
    start = unpack(z)
    start["thrust_time_constant"] = fixed.get("thrust_time_constant", tau)
    return start


# ---- the problem ----------------------------------------------------------------------------------------------
class _Problem:
    """Residuals and Jacobian of the multiple-shooting output-error problem in the optimiser's variables
    z = [free parameters (log for positive ones, scaled for the rest), initial states of every segment]."""

    def __init__(self, seg: Segments, rig: Rig, free: List[str], base: Dict[str, float], sigma: np.ndarray):
        self.seg, self.rig, self.free = seg, rig, free
        self.base = np.array([base[n] for n in PARAMETERS])
        self.scale = {n: (abs(base[n]) if n in SIGNED else TAU_UNIT) for n in free if n not in POSITIVE}
        for n in SIGNED:
            if n in self.scale:
                self.scale[n] = max(self.scale[n], 1e-4)
        self.P, self.S = len(free), seg.n
        k, s = np.nonzero(seg.mask)
        order = np.lexsort((k, s))  # rows grouped by segment, so each segment's rows are one block
        self.k, self.s = k[order], s[order]
        self.sigma = sigma
        self.meas = seg.y[self.k, self.s] / sigma
        self.rows = np.searchsorted(self.s, np.arange(self.S + 1))  # segment s owns rows rows[s]:rows[s+1] (x2)
        self.sim_time = 0.0
        self.nsim = 0

    # parameters <-> z
    def z_params(self, p: Dict[str, float]) -> np.ndarray:
        return np.array([math.log(p[n]) if n in POSITIVE else p[n] / self.scale[n] for n in self.free])

    def params(self, zp: np.ndarray) -> np.ndarray:
        full = self.base.copy()
        for name, zi in zip(self.free, zp):
            full[_IDX[name]] = math.exp(zi) if name in POSITIVE else zi * self.scale[name]
        return full

    def _simulate(self, params: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """(B, 11), (B, S, 4) -> residual rows (B, n_rows, 2) of the compared samples, scaled by sigma."""
        t0 = _time.perf_counter()
        seg = self.seg
        B = params.shape[0]
        ve0 = lag_states(seg.hv, seg.hdt, params[:, 10], np.broadcast_to(seg.hve, (B,) + seg.hve.shape))
        with np.errstate(over="ignore", invalid="ignore"):  # a trial set that blows up is held finite below
            y = simulate(params, x0, ve0, seg.v, seg.dt, seg.d, self.rig)
        self.sim_time += _time.perf_counter() - t0
        self.nsim += 1
        r = y[self.k, :, self.s] / self.sigma - self.meas[:, None, :]  # (rows, B, 2)
        r = np.where(np.isfinite(r), r, 1e6)
        return np.moveaxis(r, 1, 0)

    def split(self, z):
        return z[:self.P], z[self.P:].reshape(self.S, 4)

    def fun(self, z) -> np.ndarray:
        zp, x0 = self.split(np.asarray(z, float))
        return self._simulate(self.params(zp)[None], x0[None])[0].reshape(-1)

    def jac(self, z, f0=None) -> np.ndarray:
        zp, x0 = self.split(np.asarray(z, float))
        P, S = self.P, self.S
        hp = 1e-6 * np.maximum(1.0, np.abs(zp))
        hx = np.array([1e-6, 1e-6, 1e-5, 1e-5])
        params = np.repeat(self.params(zp)[None], 1 + P + 4, axis=0)
        for i in range(P):
            zz = zp.copy()
            zz[i] += hp[i]
            params[1 + i] = self.params(zz)
        x = np.repeat(x0[None], 1 + P + 4, axis=0)
        for j in range(4):
            x[1 + P + j, :, j] += hx[j]
        r = self._simulate(params, x)  # (B, rows, 2)
        n = r.shape[1]
        J = np.zeros((n, 2, P + 4 * S))
        for i in range(P):
            J[:, :, i] = (r[1 + i] - r[0]) / hp[i]
        for j in range(4):
            col = (r[1 + P + j] - r[0]) / hx[j]  # (rows, 2): each row belongs to one segment's state
            J[np.arange(n), :, P + 4 * self.s + j] = col
        return J.reshape(2 * n, P + 4 * S)


def _reduced(problem: _Problem, J: np.ndarray, r: np.ndarray):
    """Per-segment curvature H_s and gradient g_s of the free parameters, each segment's own initial state
    projected out (what the parameters must explain whatever that segment's start)."""
    P = problem.P
    H, g = [], []
    for s in range(problem.S):
        a, b = 2 * problem.rows[s], 2 * problem.rows[s + 1]
        Gs = J[a:b, :P]
        As = J[a:b, P + 4 * s:P + 4 * s + 4]
        q, _ = np.linalg.qr(As)
        Gp = Gs - q @ (q.T @ Gs)
        rp = r[a:b] - q @ (q.T @ r[a:b])
        H.append(Gp.T @ Gp)
        g.append(Gp.T @ rp)
    return np.array(H), np.array(g)


def _noise_floor(logs: Sequence[Log], rig: Rig) -> np.ndarray:
    """Per axis, the RMS of the angles about their smoothed course [rad], at least a count's RMS
    quantisation error: the weight of each axis's residuals."""
    parts = []
    for log in logs:
        dt = float(np.median(np.diff(log.time)))
        ys, _, _ = _smooth(log, dt)
        parts.append(log.y - ys)
    e = np.vstack(parts)
    q = np.array([2 * math.pi / c / math.sqrt(12) if c else 0.0 for c in (rig.counts_pitch, rig.counts_yaw)])
    return np.maximum(np.sqrt((e ** 2).mean(axis=0)), np.maximum(q, 1e-6))


def _refusals(free: Sequence[str], directions: Sequence[Tuple[np.ndarray, float]], misfit: str = "") -> List[str]:
    """One message per axis whose scale some direction leaves free: the axis (by the direction's weight on each
    axis's parameters), its free parameters, the largest spread [relative, 1 sigma] and what to fix."""
    worst: Dict[str, float] = {}
    for vec, spread in directions:
        weight = {axis: float(sum(vec[i] ** 2 for i, n in enumerate(free) if n in group))
                  for axis, group in (("pitch", PITCH_GROUP), ("yaw", YAW_GROUP))}
        axis = "pitch" if weight["pitch"] > 0.8 else "yaw" if weight["yaw"] > 0.8 else "both"
        worst[axis] = max(worst.get(axis, 0.0), spread)
    out = []
    for axis, spread in worst.items():
        groups = {"pitch": PITCH_GROUP, "yaw": YAW_GROUP, "both": PITCH_GROUP + YAW_GROUP}[axis]
        names = [n for n in groups if n in free]
        what = "the pitch and yaw scales" if axis == "both" else f"the {axis} scale"
        scale_fixed = {"pitch": {"Ma", "la"}.isdisjoint(free), "yaw": not {"Jy", "Kyy", "Kyp", "Dy"} <= set(free)}
        settled = scale_fixed["pitch"] and scale_fixed["yaw"] if axis == "both" else scale_fixed[axis]
        advice = (f"the fixed values set this scale already, so the log itself does not hold it{misfit}: log a "
                  f"longer or richer experiment (heli-cosim excite), with every applied voltage sample"
                  if settled else FIX_ADVICE[axis])
        out.append(f"the log does not determine {what}: {', '.join(names)} can change together by "
                   f"+-{min(100 * 1.96 * spread, 999):.0f} % (95 %) at nearly the same fit; {advice}")
    return sorted(out)


PRECISION = 1e-4  # relative (the lag: per 10 ms), the smallest standard error stated
INFLATION = 5.0  # how much wider than the Jacobian's the true spread of a direction may be (3-8x measured)


def _early_check(problem: "_Problem", z0: np.ndarray, weak: float) -> None:
    """Refuse before the fit what the starting point already shows: a direction whose Jacobian spread, at the
    noise floor and widened by :data:`INFLATION`, exceeds ``weak``.  The curvature depends on where the
    parameters are, not on how well they fit, so the starting point tells it; the full check (bootstrap) runs
    again at the optimum."""
    J = problem.jac(z0)
    H_s, _ = _reduced(problem, J, np.zeros(J.shape[0]))
    unit = np.array([abs(problem.params(z0[:problem.P])[_IDX[n]]) / problem.scale[n] if n in SIGNED else 1.0
                     for n in problem.free])
    evals, evecs = np.linalg.eigh(np.diag(unit) @ H_s.sum(axis=0) @ np.diag(unit))
    spreads = INFLATION * np.sqrt(1.0 / np.maximum(evals, 1e-300))
    problems = _refusals(problem.free, [(vec, sp) for sp, vec in zip(spreads, evecs.T) if sp > weak])
    if problems:
        raise InputError(problems)


def _fit_states(problem: _Problem, zp: np.ndarray, x0: np.ndarray, nfev: int = 10) -> np.ndarray:
    """Initial states of every segment for fixed parameters (Gauss-Newton per segment, all segments at once)."""
    P, S = problem.P, problem.S
    x = x0.copy()
    for _ in range(nfev):
        z = np.concatenate([zp, x.reshape(-1)])
        r = problem.fun(z)
        J = problem.jac(z)[:, P:]
        step = np.zeros((S, 4))
        for s in range(S):
            a, b = 2 * problem.rows[s], 2 * problem.rows[s + 1]
            A = J[a:b, 4 * s:4 * s + 4]
            step[s] = np.linalg.lstsq(A, -r[a:b], rcond=None)[0]
        x = x + step
        if np.abs(step).max() < 1e-9:
            break
    return x


def _check_fixed(fixed: Dict[str, float]) -> None:
    """Refuse fixed names that are not parameters of (1)-(2) or the lag, all at once."""
    unknown = sorted(set(fixed) - set(PARAMETERS))
    if unknown:
        raise InputError([f"--fix {n}: not a parameter of (1)-(2); one of {', '.join(PARAMETERS)}" for n in unknown])


def _parts(logs: Sequence[Log], rig: Rig, opts: FitOptions) -> Tuple[Segments, Optional[Segments]]:
    """The estimation segments and the validation ones (None when nothing is held back).

    Raises
    ------
    InputError
        When the logs give fewer than two estimation segments.
    """
    est = _cut(logs, rig, opts, "estimation")
    val = _cut(logs, rig, opts, "validation") if opts.validation > 0 else None
    if est is None or est.n < 2:
        raise InputError(["the logs are too short for two estimation segments"])
    return est, val


def _prepare(logs: Sequence[Log], rig: Rig, fixed: Dict[str, float], opts: FitOptions):
    """What the fit starts from: the estimation and validation segments (:func:`_parts`), the noise floor
    [rad] (2,) and the starting values [SI], after refusing unknown fixed names."""
    _check_fixed(fixed)
    est, val = _parts(logs, rig, opts)
    sigma = _noise_floor(logs, rig)
    start = _starting_values(logs, rig, opts, fixed)
    return est, val, sigma, start


def _initial_point(problem: _Problem, start: Dict[str, float], x0: np.ndarray):
    """The optimiser's start z0 and its bounds (lb, ub).

    A positive parameter stays within a factor of 1000 of its start (a wandering scale stays finite), the lag
    within 0 ... 1 s; the segments' initial states ``x0`` (S, 4) are free.
    """
    free = problem.free
    z0 = np.concatenate([problem.z_params(start), x0.reshape(-1)])
    lb = np.full(len(z0), -np.inf)
    ub = np.full(len(z0), np.inf)
    for i, n in enumerate(free):
        if n in POSITIVE:
            lb[i], ub[i] = z0[i] - math.log(1e3), z0[i] + math.log(1e3)
    if "thrust_time_constant" in free:
        i = free.index("thrust_time_constant")
        lb[i], ub[i] = 0.0, 1.0 / TAU_UNIT  # 0 ... 1 s
        z0[i] = min(max(z0[i], 0.0), ub[i])
    return z0, lb, ub


def _solve(problem: _Problem, start: Dict[str, float], opts: FitOptions):
    """The least-squares fit from the starting values [SI] and the segments' smoothed initial states, after
    the early identifiability check (scipy's ``OptimizeResult``)."""
    from scipy.optimize import least_squares
    z0, lb, ub = _initial_point(problem, start, problem.seg.x0)
    _early_check(problem, z0, opts.weak)
    return least_squares(problem.fun, z0, jac=problem.jac, bounds=(lb, ub), x_scale="jac", method="trf",
                         max_nfev=opts.max_nfev, ftol=1e-10, xtol=1e-10, gtol=1e-10)


def _bootstrap_covariance(H_s: np.ndarray, g_s: np.ndarray, S: int, P: int, opts: FitOptions) -> np.ndarray:
    """Covariance (P, P) of the parameters in z over bootstrap replicates of the segments.

    Each replicate draws the S segments with replacement and takes one Gauss-Newton step from the optimum
    with their curvatures ``H_s`` (S, P, P) and gradients ``g_s`` (S, P), so that the correlation of the
    residuals within a segment is kept.
    """
    rng = np.random.default_rng(opts.seed)
    deltas = np.empty((opts.bootstrap, P))
    for b in range(opts.bootstrap):
        w = rng.multinomial(S, np.full(S, 1.0 / S)).astype(float)
        Hb = np.tensordot(w, H_s, axes=1)
        gb = w @ g_s
        deltas[b] = -np.linalg.lstsq(Hb, gb, rcond=None)[0]
    deltas -= deltas.mean(axis=0)
    return np.cov(deltas.T).reshape(P, P)


def _spectrum(free: List[str], Hrel: np.ndarray, cov_b_rel: np.ndarray, s2: float, weak: float):
    """The directions of the curvature in relative units and how far each is determined.

    Parameters
    ----------
    free : list of str
    Hrel : ndarray, shape (P, P)
        Curvature in relative units (log for the positive parameters, share of |p| for the cross-couplings,
        10 ms for the lag).
    cov_b_rel : ndarray, shape (P, P)
        Bootstrap covariance in the same units.
    s2 : float
        Residual variance (in units of the noise floor).
    weak : float
        Spread beyond which a direction counts as not determined.

    Returns
    -------
    (list of dict, list of (ndarray, float))
        One entry per eigenvalue for the report, and the undetermined directions with their spreads.
    """
    evals, evecs = np.linalg.eigh(Hrel)
    spectrum, refuse = [], []
    lam_max = max(evals.max(), 1e-300)
    for lam, vec in zip(evals, evecs.T):
        spread = float(math.sqrt(max(vec @ cov_b_rel @ vec, 0.0)))
        jac_spread = float(math.sqrt(s2 / max(lam, 1e-300)))
        involved = [free[i] for i in np.argsort(-np.abs(vec)) if abs(vec[i]) > 0.25]
        entry = {"eigenvalue": float(lam), "relative": float(lam / lam_max), "se_jacobian": jac_spread,
                 "se_bootstrap": spread, "direction": {free[i]: float(vec[i]) for i in range(len(free))},
                 "involved": involved}
        spectrum.append(entry)
        if spread > weak or lam / lam_max < 1e-9:
            entry["determined"] = False
            refuse.append((vec, max(spread, jac_spread)))
        else:
            entry["determined"] = True
    return spectrum, refuse


def _uncertainty(problem: _Problem, sol, opts: FitOptions):
    """Curvature and spread at the optimum ``sol``.

    Returns
    -------
    tuple
        The parameter vector (11,) [SI], the residuals (in units of the noise floor), the Jacobian and
        bootstrap covariances of the free parameters in z (P, P), the spectrum entries and the undetermined
        directions (:func:`_spectrum`).
    """
    free = problem.free
    zp, _ = problem.split(sol.x)
    p_hat = problem.params(zp)
    r = sol.fun
    J = problem.jac(sol.x)
    n_res, n_var = J.shape
    s2 = float(r @ r) / max(1, n_res - n_var)
    H_s, g_s = _reduced(problem, J, r)
    # relative units: d(log p) for the positive parameters (their z already), d p / |p| for the
    # cross-couplings, 10 ms for the lag; unit = dz / d(relative)
    unit = np.array([abs(p_hat[_IDX[n]]) / problem.scale[n] if n in SIGNED else 1.0 for n in free])
    H = H_s.sum(axis=0)
    Hrel = np.diag(unit) @ H @ np.diag(unit)
    cov_j = s2 * np.linalg.pinv(H)
    cov_b = _bootstrap_covariance(H_s, g_s, problem.S, problem.P, opts)
    cov_b_rel = np.diag(1.0 / unit) @ cov_b @ np.diag(1.0 / unit)
    spectrum, refuse = _spectrum(free, Hrel, cov_b_rel, s2, opts.weak)
    return p_hat, r, cov_j, cov_b, spectrum, refuse


def _refuse_undetermined(free: List[str], refuse, r: np.ndarray) -> None:
    """Raise the refusals of the undetermined directions, if any, saying when the residuals ``r`` (in units
    of each axis's noise floor) point to a model that does not fit."""
    if not refuse:
        return
    rms = np.sqrt((r.reshape(-1, 2) ** 2).mean(axis=0))
    misfit = (f" (the residual is {rms.max():.1f}x the noise floor: unmodelled dynamics or a missing input)"
              if rms.max() > 1.5 else "")
    raise InputError(_refusals(free, refuse, misfit))


def _intervals(problem: _Problem, estimate: Dict[str, float], cov_j: np.ndarray, cov_b: np.ndarray):
    """Standard errors and 95 % intervals of the free parameters [SI].

    Returns
    -------
    (dict, dict, dict, ndarray)
        Jacobian and bootstrap standard errors, the intervals (lo, hi), and the bootstrap standard errors in z
        (P,) as corrected here (for the correlations).
    """
    free, S = problem.free, problem.S
    se_zj, se_zb = np.sqrt(np.clip(np.diag(cov_j), 0, None)), np.sqrt(np.clip(np.diag(cov_b), 0, None))
    # the fit's own precision (finite-difference Jacobian, stopping tolerances): an interval no narrower than
    # this, which only a noise-free log comes near
    se_zj, se_zb = np.maximum(se_zj, PRECISION), np.maximum(se_zb, PRECISION)
    # few segments for many parameters: the bootstrap's variance times S / (S - P) and Student's quantile
    # with S - P degrees of freedom (the small-cluster corrections of a cluster-robust covariance)
    from scipy.stats import t as student
    dof = max(S - problem.P, 1)
    se_zb = se_zb * math.sqrt(S / dof)
    quantile = float(student.ppf(0.975, dof))
    se_j, se_b, interval = {}, {}, {}
    for i, n in enumerate(free):
        if n in POSITIVE:  # log-normal: the interval stays positive
            val_ = estimate[n]
            se_j[n], se_b[n] = val_ * se_zj[i], val_ * se_zb[i]
            wide = max(se_zj[i], se_zb[i])
            interval[n] = (val_ * math.exp(-quantile * wide), val_ * math.exp(quantile * wide))
        else:
            se_j[n], se_b[n] = problem.scale[n] * se_zj[i], problem.scale[n] * se_zb[i]
            wide = max(se_j[n], se_b[n])
            lo = estimate[n] - quantile * wide
            interval[n] = (max(lo, 0.0) if n == "thrust_time_constant" else lo, estimate[n] + quantile * wide)
    return se_j, se_b, interval, se_zb


def _correlation(free: List[str], cov_b: np.ndarray, se_zb: np.ndarray):
    """The bootstrap correlations of the free parameters: as a matrix (P, P) and as the report's nested dict
    (each parameter's correlation with every other), from the covariance and standard errors in z."""
    corr_m = cov_b / np.outer(np.maximum(se_zb, 1e-300), np.maximum(se_zb, 1e-300))
    correlation = {a: {b: float(corr_m[i, j]) for j, b in enumerate(free) if j != i} for i, a in enumerate(free)}
    return corr_m, correlation


def _warnings(free: List[str], estimate: Dict[str, float], interval, corr_m: np.ndarray) -> List[str]:
    """Warnings of parameters the log determines poorly (an interval wider than the estimate) and of pairs
    that trade off (|correlation| above 0.95)."""
    warnings = []
    for n in free:
        lo, hi = interval[n]
        if hi - lo > abs(estimate[n]):
            warnings.append(f"{n}: the log determines it poorly: its 95 % interval [{lo:.4g}, {hi:.4g}] is wider "
                            f"than the estimate {estimate[n]:.4g}")
    for i, a in enumerate(free):
        for j, b in enumerate(free[i + 1:], i + 1):
            if abs(corr_m[i, j]) > 0.95:
                warnings.append(f"{a} and {b} trade off (correlation {corr_m[i, j]:+.2f}): the log fixes a "
                                f"combination of the two better than either")
    return warnings


def _figures(prob: _Problem, z: np.ndarray, part: str, logs: Sequence[Log], traces: Optional[list]):
    """Fit percentages per log and axis at ``z``, and the residuals [rad] (rows, 2).

    When ``traces`` is a list, each log's measured and simulated angles [rad] of ``part`` are appended to it.
    """
    sigma = prob.sigma
    res = prob.fun(z).reshape(-1, 2) * sigma
    meas = prob.meas * sigma
    out = {}
    for j, log in enumerate(logs):
        rows = prob.seg.log[prob.s] == j
        if rows.any():
            out[log.name] = {axis: fit_percent(meas[rows, a], meas[rows, a] + res[rows, a])
                             for a, axis in enumerate(("pitch", "yaw"))}
            if traces is not None:
                traces.append({"log": log.name, "part": part, "time": prob.seg.t[prob.k[rows], prob.s[rows]],
                               "measured": meas[rows], "simulated": meas[rows] + res[rows],
                               "segment": prob.s[rows]})
    return out, res


def _validation(val: Optional[Segments], problem: _Problem, estimate: Dict[str, float], logs: Sequence[Log],
                traces: Optional[list]) -> Dict[str, Dict[str, float]]:
    """Fit percentages on the held-back segments: the parameters at ``estimate`` [SI], only the segments'
    initial states fitted."""
    if val is None or not val.n:
        return {}
    vprob = _Problem(val, problem.rig, problem.free, {n: estimate[n] for n in PARAMETERS}, problem.sigma)
    zv = vprob.z_params(estimate)
    xv = _fit_states(vprob, zv, val.x0, nfev=6)
    return _figures(vprob, np.concatenate([zv, xv.reshape(-1)]), "validation", logs, traces)[0]


def identify(logs: Sequence[Log], rig: Rig, fixed: Dict[str, float], opts: Optional[FitOptions] = None,
             keep_traces: bool = True) -> Identification:
    """Identify (1)-(2) and the thrust lag from logs.

    Parameters
    ----------
    logs : sequence of Log
        Checked logs (:func:`heli_cosim.identify.logs.read_logs`).
    rig : Rig
        What the user states: V_max, stops, encoders.
    fixed : dict
        Parameters held at measured values (SI units), e.g. ``{"Ma": 1.3872, "la": 0.186, "Jy": 0.0432}``.
    opts : FitOptions, optional
    keep_traces : bool
        Keep the measured and simulated angles of every segment for the report's figures.

    Returns
    -------
    Identification

    Raises
    ------
    InputError
        When the logs do not determine some parameter direction: one message per direction, naming what to fix.
    """
    opts = opts or FitOptions()
    timings: Dict[str, float] = {}
    t0 = _time.perf_counter()
    est, val, sigma, start = _prepare(logs, rig, fixed, opts)
    timings["start"] = _time.perf_counter() - t0

    free = [n for n in PARAMETERS if n not in fixed]
    problem = _Problem(est, rig, free, start, sigma)
    t1 = _time.perf_counter()
    sol = _solve(problem, start, opts)
    timings["fit"] = _time.perf_counter() - t1
    timings["fit_simulation"] = problem.sim_time

    t2 = _time.perf_counter()
    p_hat, r, cov_j, cov_b, spectrum, refuse = _uncertainty(problem, sol, opts)
    timings["uncertainty"] = _time.perf_counter() - t2
    _refuse_undetermined(free, refuse, r)
    estimate = {n: float(p_hat[_IDX[n]]) for n in PARAMETERS}
    se_j, se_b, interval, se_zb = _intervals(problem, estimate, cov_j, cov_b)
    corr_m, correlation = _correlation(free, cov_b, se_zb)

    t3 = _time.perf_counter()
    traces: List[Dict[str, np.ndarray]] = []
    fit_est, res_est = _figures(problem, sol.x, "estimation", logs, traces if keep_traces else None)
    fit_val = _validation(val, problem, estimate, logs, traces if keep_traces else None)
    timings["validation"] = _time.perf_counter() - t3
    timings["total"] = _time.perf_counter() - t0
    return Identification(
        free=free, fixed=dict(fixed), estimate=estimate, se_jacobian=se_j, se_bootstrap=se_b, interval=interval,
        correlation=correlation, warnings=_warnings(free, estimate, interval, corr_m),
        fit_estimation=fit_est, fit_validation=fit_val,
        residual_rms={a: float(np.sqrt((res_est[:, i] ** 2).mean())) for i, a in enumerate(("pitch", "yaw"))},
        noise_floor={a: float(sigma[i]) for i, a in enumerate(("pitch", "yaw"))}, spectrum=spectrum,
        timings=timings, nfev=int(sol.nfev), segments={"estimation": est.n, "validation": val.n if val else 0},
        traces=traces, start={n: float(start[n]) for n in PARAMETERS})
