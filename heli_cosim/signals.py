"""Reference and disturbance signals: value and first two time derivatives.

Every signal evaluates on an array of times and returns ``(value, d/dt,
d2/dt2)`` arrays, exactly (analytic derivatives) for the closed-form kinds.
No expression evaluation of any kind: a signal is one of the kinds below.

* ``constant``: ``value``.
* ``sine``: ``offset + sum_i amplitude_i sin(omega_i t + phase_i)``; one term
  (``amplitude``, ``omega`` [rad/s], ``phase`` [rad]) or several
  (``terms = [{amplitude, omega, phase}, ...]``).
* ``step``: a smoothed step from ``initial`` to ``final`` starting at
  ``time`` [s] and lasting ``rise_time`` [s], shaped by the quintic
  ``10 s^3 - 15 s^4 + 6 s^5`` (continuous value, rate and acceleration).
* ``filtered_step``: a step from ``initial`` to ``final`` at ``time`` [s]
  through the critically damped filter ``omega_n^2 / (s + omega_n)^2``
  (``omega_n`` [rad/s]), with exact derivatives.
* ``table``: linear interpolation of a CSV table (columns ``time, value`` and
  optionally ``value_dot, value_ddot``); missing derivative columns are
  central differences of the table (``numpy.gradient``), also interpolated.
  Held constant outside the table.
* ``none``: zero (disturbances only).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence, Tuple

import numpy as np

__all__ = ["Signal", "Constant", "Sine", "SmoothStep", "FilteredStep", "Table", "Zero"]

Triple = Tuple[np.ndarray, np.ndarray, np.ndarray]


class Signal:
    """Base class: ``evaluate(t)`` returns value, rate, acceleration arrays."""

    def evaluate(self, t: np.ndarray) -> Triple:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Zero(Signal):
    def evaluate(self, t):
        z = np.zeros_like(t, dtype=float)
        return z, z.copy(), z.copy()


@dataclass(frozen=True)
class Constant(Signal):
    value: float

    def evaluate(self, t):
        z = np.zeros_like(t, dtype=float)
        return z + self.value, z.copy(), z.copy()


@dataclass(frozen=True)
class Sine(Signal):
    """``offset + sum(a sin(w t + p))`` over ``terms`` of ``(a, w, p)``."""

    terms: Tuple[Tuple[float, float, float], ...]
    offset: float = 0.0

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        y = np.full_like(t, self.offset)
        dy = np.zeros_like(t)
        ddy = np.zeros_like(t)
        for a, w, p in self.terms:
            arg = w * t + p
            s, c = np.sin(arg), np.cos(arg)
            y += a * s
            dy += a * w * c
            ddy -= a * w * w * s
        return y, dy, ddy


@dataclass(frozen=True)
class SmoothStep(Signal):
    initial: float
    final: float
    time: float
    rise_time: float

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        s = np.clip((t - self.time) / self.rise_time, 0.0, 1.0)
        inside = (t > self.time) & (t < self.time + self.rise_time)
        span = self.final - self.initial
        shape = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
        dshape = 30.0 * s * s * (1.0 - s) ** 2 / self.rise_time
        ddshape = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / self.rise_time ** 2
        return (self.initial + span * shape, np.where(inside, span * dshape, 0.0),
                np.where(inside, span * ddshape, 0.0))


@dataclass(frozen=True)
class FilteredStep(Signal):
    """A step from ``initial`` to ``final`` at ``time`` [s] passed through the
    critically damped second-order filter omega_n^2 / (s + omega_n)^2
    (``omega_n`` [rad/s]): y = initial + span (1 - (1 + w tau) e^(-w tau)),
    tau = t - time, with its exact first and second derivatives (continuous
    value and rate; the acceleration jumps to span w^2 at the step)."""

    initial: float
    final: float
    time: float
    omega_n: float

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        tau = np.maximum(t - self.time, 0.0)
        w = self.omega_n
        span = self.final - self.initial
        decay = np.exp(-w * tau)
        after = t >= self.time
        y = self.initial + span * (1.0 - (1.0 + w * tau) * decay)
        dy = np.where(after, span * w * w * tau * decay, 0.0)
        ddy = np.where(after, span * w * w * decay * (1.0 - w * tau), 0.0)
        return np.where(after, y, self.initial), dy, ddy


@dataclass(frozen=True)
class Table(Signal):
    times: Tuple[float, ...]
    values: Tuple[float, ...]
    rates: Tuple[float, ...]
    accelerations: Tuple[float, ...]

    @classmethod
    def from_columns(cls, times: Sequence[float], values: Sequence[float],
                     rates: Sequence[float] | None = None,
                     accelerations: Sequence[float] | None = None) -> "Table":
        tt = np.asarray(times, dtype=float)
        vv = np.asarray(values, dtype=float)
        rr = np.gradient(vv, tt) if rates is None else np.asarray(rates, dtype=float)
        aa = np.gradient(rr, tt) if accelerations is None else np.asarray(accelerations, dtype=float)
        return cls(tuple(tt), tuple(vv), tuple(rr), tuple(aa))

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        tt = np.asarray(self.times)
        return (np.interp(t, tt, self.values), np.interp(t, tt, self.rates),
                np.interp(t, tt, self.accelerations))


def stack(signals: List[Signal], t: np.ndarray) -> np.ndarray:
    """Evaluate several signals on ``t``: array of shape (len(t), 3 * len(signals)),
    columns ``[s0, s0_dot, s0_ddot, s1, ...]``."""
    cols = []
    for s in signals:
        cols.extend(s.evaluate(t))
    return np.column_stack(cols)
