"""The plant model of identification: eqs (1)-(2) with the rig's extras
(amplifier clipping at V_max, a first-order thrust lag, pitch stops), as
``fmu_src/plant/sources/heli_plant.c`` computes them, simulated for many
parameter sets and many segments at once with numpy.

Pure numerics: no files, no FMUs.  The arithmetic follows the C plant term by
term; the thrust lag is integrated in closed form over each zero-order-hold
interval (the C plant runs it through RK4 at 0.25 ms, which agrees to far
below an encoder count), so that a lag of 0 s is no special case and a short
lag is no stiff one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["PARAMETERS", "PITCH_GROUP", "YAW_GROUP", "POSITIVE", "G", "Rig", "simulate", "lag_states",
           "MAX_STEP"]

# The estimated parameters, in the order of every parameter vector here: the ten of (1)-(2) and the lag.
PARAMETERS = ("Jp", "Jy", "Ma", "la", "Dp", "Dy", "Kpp", "Kpy", "Kyp", "Kyy", "thrust_time_constant")
UNITS = {"Jp": "kg.m^2", "Jy": "kg.m^2", "Ma": "kg", "la": "m", "Dp": "N.m.s/rad", "Dy": "N.m.s/rad",
         "Kpp": "N.m/V", "Kpy": "N.m/V", "Kyp": "N.m/V", "Kyy": "N.m/V", "thrust_time_constant": "s"}
# The parameters that move together along each axis's near-free scale (CONVENTIONS: identifiability).
PITCH_GROUP = ("Jp", "Kpp", "Kpy", "Dp", "Ma", "la")
YAW_GROUP = ("Jy", "Kyp", "Kyy", "Dy")
POSITIVE = ("Jp", "Jy", "Ma", "la", "Dp", "Dy", "Kpp", "Kyy")  # strictly positive on any rig of this form
G = 9.81  # [m/s^2] the plant FMU's default g, fixed (the scale it would set is the one fixes break)
MAX_STEP = 1e-3  # [s] longest RK4 step; a coarser log is integrated in equal substeps
_IDX = {name: i for i, name in enumerate(PARAMETERS)}


@dataclass(frozen=True)
class Rig:
    """What the user states about a rig and identification does not estimate.

    Attributes
    ----------
    v_max : float
        Amplifier limit [V]: the applied voltages are clipped to +-v_max.
    pitch_min, pitch_max : float or None
        Pitch stops [rad]; None for a rig without stops.
    counts_pitch, counts_yaw : int
        Encoder counts per turn (0: the angles are not quantised).
    noise_std : float
        Angle noise [rad] as stated (written to the scenario; not used by the fit).
    """

    v_max: float = 24.0
    pitch_min: Optional[float] = -0.65
    pitch_max: Optional[float] = 0.65
    counts_pitch: int = 0
    counts_yaw: int = 0
    noise_std: float = 0.0

    @property
    def has_stops(self) -> bool:
        return self.pitch_min is not None and self.pitch_max is not None


def lag_states(v: np.ndarray, dt: np.ndarray, tau: np.ndarray, ve0: np.ndarray) -> np.ndarray:
    """The lagged voltages after running the first-order lag over ``v``.

    Parameters
    ----------
    v : ndarray, shape (K, S, 2)
        Clipped voltages [V], each held over its interval.
    dt : ndarray, shape (K, S)
        The intervals [s].
    tau : ndarray, shape (B,)
        Lag time constants [s] (0: no lag).
    ve0 : ndarray, shape (B, S, 2)
        Lagged voltages at the start [V].

    Returns
    -------
    ndarray, shape (B, S, 2)
        The lagged voltages at the end [V].
    """
    ve = np.array(ve0, dtype=float)
    inv = np.where(tau > 0, 1.0 / np.maximum(tau, 1e-300), np.inf)[:, None]
    for k in range(v.shape[0]):
        decay = np.exp(-dt[k][None, :] * inv)[..., None]  # (B, S, 1); exp(-inf) = 0 without a lag
        ve = v[k][None] + (ve - v[k][None]) * decay
    return ve


def simulate(params: np.ndarray, x0: np.ndarray, ve0: np.ndarray, v: np.ndarray, dt: np.ndarray,
             d: Optional[np.ndarray], rig: Rig, g: float = G) -> np.ndarray:
    """Simulated angles of many parameter sets on many segments.

    Parameters
    ----------
    params : ndarray, shape (B, 11)
        Parameter sets in the order of :data:`PARAMETERS` (SI units).
    x0 : ndarray, shape (B, S, 4)
        Initial states [theta, phi, theta_dot, phi_dot] [rad, rad, rad/s, rad/s] of each set and segment.
    ve0 : ndarray, shape (B, S, 2)
        Initial lagged voltages [V].
    v : ndarray, shape (K, S, 2)
        Voltages [V] applied over each of the K intervals, clipped to +-V_max here.
    dt : ndarray, shape (K, S)
        Interval lengths [s] (an uneven log has uneven ones).
    d : ndarray, shape (K, S, 2), or None
        Known disturbance added to the pitch / yaw accelerations [rad/s^2], or None.
    rig : Rig
        V_max and the stops.
    g : float
        Gravity [m/s^2].

    Returns
    -------
    ndarray, shape (K + 1, B, S, 2)
        Pitch and yaw [rad] at the K + 1 sample times.
    """
    accel = _accelerations(params, g)
    tau = params[:, 10:11]  # (B, 1) [s]: broadcasts over the segments
    vc = np.clip(v, -rig.v_max, rig.v_max)
    th, ph, thd, phd = (np.array(x0[..., j], dtype=float) for j in range(4))
    vep, vey = np.array(ve0[..., 0], dtype=float), np.array(ve0[..., 1], dtype=float)
    out = np.empty((v.shape[0] + 1,) + th.shape + (2,))
    out[0, ..., 0], out[0, ..., 1] = th, ph
    _integrate(out, (th, ph, thd, phd), (vep, vey), vc, dt, d, tau, accel, rig)
    return out


def _accelerations(params: np.ndarray, g: float):
    """The right-hand side of (1)-(2) for many parameter sets, its coefficients computed once.

    Parameters
    ----------
    params : ndarray, shape (B, 11)
        Parameter sets in the order of :data:`PARAMETERS` (SI units).
    g : float
        Gravity [m/s^2].

    Returns
    -------
    callable
        ``accel(theta, theta_dot, phi_dot, Vp, Vy, dk) -> (theta_ddot, phi_ddot)`` [rad, rad/s, rad/s, V, V,
        rad/s^2 or None -> rad/s^2], broadcasting (B, 1) coefficients over (B, S) states.
    """
    p = params[:, :, None]  # (B, 11, 1): each parameter broadcasts over the segments
    Jp, Jy, Ma, la, Dp, Dy, Kpp, Kpy, Kyp, Kyy, _ = (p[:, i] for i in range(11))
    mal2 = Ma * la * la
    inv_ip = 1.0 / (Jp + mal2)
    mgl = Ma * g * la

    def accel(th, thd, phd, vp, vy, dk):
        s, c = np.sin(th), np.cos(th)
        thd, phd = np.clip(thd, -1e3, 1e3), np.clip(phd, -1e3, 1e3)  # a diverging trial stays finite
        sc = s * c
        thdd = (Kpp * vp + Kpy * vy - mgl * c - Dp * thd - mal2 * phd * phd * sc) * inv_ip
        phdd = (Kyp * vp + Kyy * vy - Dy * phd + 2.0 * mal2 * phd * thd * sc) / (Jy + mal2 * c * c)
        if dk is not None:
            thdd = thdd + dk[0]
            phdd = phdd + dk[1]
        return thdd, phdd

    return accel


def _substeps(dt: np.ndarray) -> np.ndarray:
    """RK4 substeps of each interval: the fewest equal ones of at most :data:`MAX_STEP` for the longest of
    its segments' intervals ``dt`` (K, S) [s], at least one."""
    return np.maximum(1, np.ceil(dt.max(axis=1) / MAX_STEP * (1 - 1e-12)).astype(int))


def _integrate(out: np.ndarray, x, ve, vc: np.ndarray, dt: np.ndarray, d: Optional[np.ndarray], tau: np.ndarray,
               accel, rig: Rig) -> None:
    """Integrate all parameter sets and segments over the K intervals, writing the angles to ``out[1:]``.

    ``x`` are the initial (theta, phi, theta_dot, phi_dot) and ``ve`` the lagged voltages (pitch, yaw), each
    (B, S) [rad, rad/s, V]; ``vc`` (K, S, 2) the clipped voltages [V], ``dt`` (K, S) the intervals [s], ``d``
    the disturbance [rad/s^2] or None, ``tau`` (B, 1) the lags [s], ``accel`` from :func:`_accelerations`.
    The loop stays whole, with no call per step beyond the four of ``accel``: it is the hot path.
    """
    th, ph, thd, phd = x
    vep, vey = ve
    inv_tau = np.where(tau > 0, 1.0 / np.maximum(tau, 1e-300), np.inf)
    K = vc.shape[0]
    stops = rig.has_stops
    n_sub = _substeps(dt) if K else []
    for k in range(K):
        vp, vy = vc[k, :, 0][None], vc[k, :, 1][None]
        dk = None if d is None else (d[k, :, 0][None], d[k, :, 1][None])
        m = int(n_sub[k])
        h = dt[k][None] / m
        for _ in range(m):
            # the lagged voltage, V + (Ve - V) exp(-s / tau) for a held input, taken at its exact mean over
            # the step: smooth in tau down to 0 (where it is V, as in the plant), which sampling it at the RK4
            # nodes is not for a lag shorter than the step
            e_full = np.exp(-h * inv_tau)
            mean = np.where(tau > 0, tau / np.where(h > 0, h, 1.0) * (1.0 - e_full), 0.0)  # h = 0: padding
            vpm, vym = vp + (vep - vp) * mean, vy + (vey - vy) * mean
            vp2, vy2 = vp + (vep - vp) * e_full, vy + (vey - vy) * e_full
            a1, b1 = accel(th, thd, phd, vpm, vym, dk)
            th2, thd2, phd2 = th + 0.5 * h * thd, thd + 0.5 * h * a1, phd + 0.5 * h * b1
            a2, b2 = accel(th2, thd2, phd2, vpm, vym, dk)
            th3, thd3, phd3 = th + 0.5 * h * thd2, thd + 0.5 * h * a2, phd + 0.5 * h * b2
            a3, b3 = accel(th3, thd3, phd3, vpm, vym, dk)
            th4, thd4, phd4 = th + h * thd3, thd + h * a3, phd + h * b3
            a4, b4 = accel(th4, thd4, phd4, vpm, vym, dk)
            h6 = h / 6.0
            th = th + h6 * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4)
            ph = ph + h6 * (phd + 2.0 * phd2 + 2.0 * phd3 + phd4)
            thd = thd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            phd = phd + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            vep, vey = vp2, vy2
            if stops:  # as the plant: held at the stop, an outward rate zeroed
                low, high = th < rig.pitch_min, th > rig.pitch_max
                if low.any() or high.any():
                    th = np.clip(th, rig.pitch_min, rig.pitch_max)
                    thd = np.where(low & (thd < 0), 0.0, np.where(high & (thd > 0), 0.0, thd))
        if not (np.isfinite(thd).all() and np.isfinite(phd).all()):
            # a trial parameter set that blows up: held finite, so its residuals are merely huge
            th, ph, thd, phd = (np.nan_to_num(a, nan=1e3, posinf=1e3, neginf=-1e3) for a in (th, ph, thd, phd))
        out[k + 1, ..., 0], out[k + 1, ..., 1] = th, ph
