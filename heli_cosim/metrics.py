"""Tracking and effort metrics of a run (pure numpy on the recorded array).

Every metric is per axis (``pitch``: theta and Vp, ``yaw``: phi and Vy) and
uses the samples with ``time >= settle_time`` only:

* ``rms_error`` [rad]: root mean square of z1 = x1 - xd;
* ``max_abs_error`` [rad]: largest |z1|;
* ``iae`` [rad s]: integral of |z1| (rectangle rule at the recording interval);
* ``rms_voltage`` [V]: RMS of the applied input sat(u) (control effort);
* ``saturated_fraction`` [-]: share of samples with sat(u) != u;
* ``peak_abs_u`` [V]: largest |u| before saturation;
* ``rms_nn`` [rad/s2]: RMS of the NN compensation term F^-1 W^T H;
* ``windup_fraction`` [-]: share of samples whose u before saturation is
  more than ten times the applied sat(u) (the controller asks for an order
  of magnitude more than the actuator gives: it has wound up);
* ``chatter`` [V]: RMS of the change of the applied voltage sat(u) from one
  recorded sample to the next (pairs of consecutive samples after the settle
  time).  A smooth tracking voltage changes by a few hundredths of a volt
  per 10 ms sample; a voltage switching between the bounds changes by up to
  2 S_max.  It is measured at the recording interval: a run recorded every
  step sees chatter at the control rate, one recorded every 10 ms sees it
  sampled (switching faster than the recording still shows as large jumps,
  but a sub-sample oscillation that returns to the same value does not).

The recorded samples are every ``output_interval``, so metrics are computed
at that resolution.
"""

from __future__ import annotations

import math
from typing import Dict, Optional

import numpy as np

__all__ = ["AXES", "compute_metrics", "MetricsAccumulator", "METRIC_UNITS"]

AXES = {"pitch": ("e_pitch", "Vp", "u_pitch", "nn_pitch"), "yaw": ("e_yaw", "Vy", "u_yaw", "nn_yaw")}
METRIC_UNITS = {"rms_error": "rad", "max_abs_error": "rad", "iae": "rad.s",
                "rms_voltage": "V", "saturated_fraction": "1", "peak_abs_u": "V", "windup_fraction": "1", "rms_nn": "rad/s2",
                "chatter": "V"}
WINDUP_RATIO = 10.0  # |u| / |sat(u)| beyond which a sample counts as wound up


class MetricsAccumulator:
    """The metrics of :func:`compute_metrics`, accumulated chunk by chunk, so a
    streamed run needs no copy of its samples.

    Parameters
    ----------
    settle_time : float
        [s]; samples before it are ignored.
    dt : float or None
        Recording interval [s] for the IAE; ``None``: taken from the first two
        samples seen.
    """

    def __init__(self, settle_time: float, dt: Optional[float] = None):
        self.settle_time = float(settle_time)
        self.dt = dt
        self.samples = 0
        self._last_time = None
        self._acc = {axis: dict(e2=0.0, emax=0.0, eabs=0.0, v2=0.0, sat=0, umax=0.0, wound=0, nn2=0.0, dv2=0.0,
                                pairs=0, last_v=None) for axis in AXES}

    def update(self, data: np.ndarray) -> "MetricsAccumulator":
        t = data["time"]
        if self.dt is None and len(t):
            if self._last_time is not None:
                self.dt = float(t[0] - self._last_time)
            elif len(t) > 1:
                self.dt = float(t[1] - t[0])
        if len(t):
            self._last_time = float(t[-1])
        mask = t >= self.settle_time - 1e-12
        count = int(mask.sum())
        if not count:
            return self
        self.samples += count
        for axis, (e_name, v_name, u_name, nn_name) in AXES.items():
            e, v, u, nn = data[e_name][mask], data[v_name][mask], data[u_name][mask], data[nn_name][mask]
            a = self._acc[axis]
            a["e2"] += float(np.dot(e, e))
            a["emax"] = max(a["emax"], float(np.max(np.abs(e))))
            a["eabs"] += float(np.sum(np.abs(e)))
            a["v2"] += float(np.dot(v, v))
            a["sat"] += int(np.count_nonzero(v != u))
            a["umax"] = max(a["umax"], float(np.max(np.abs(u))))
            a["wound"] += int(np.count_nonzero(np.abs(u) > WINDUP_RATIO * np.abs(v)))
            a["nn2"] += float(np.dot(nn, nn))
            # Consecutive steady samples: the steady part of a chunk is one tail of it (time grows),
            # and its first sample pairs with the previous chunk's last steady one.
            dv = np.diff(v) if a["last_v"] is None else np.diff(v, prepend=a["last_v"])
            a["dv2"] += float(np.dot(dv, dv))
            a["pairs"] += len(dv)
            a["last_v"] = float(v[-1])
        return self

    def result(self) -> Dict[str, object]:
        out: Dict[str, object] = {"settle_time": self.settle_time, "samples": self.samples}
        n = self.samples
        for axis in AXES:
            a = self._acc[axis]
            out[axis] = {k: None for k in METRIC_UNITS} if not n else {
                "rms_error": math.sqrt(a["e2"] / n),
                "max_abs_error": a["emax"],
                "iae": a["eabs"] * (self.dt or 0.0),
                "rms_voltage": math.sqrt(a["v2"] / n),
                "saturated_fraction": a["sat"] / n,
                "peak_abs_u": a["umax"],
                "windup_fraction": a["wound"] / n,
                "rms_nn": math.sqrt(a["nn2"] / n),
                "chatter": math.sqrt(a["dv2"] / a["pairs"]) if a["pairs"] else 0.0,
            }
        return out


def compute_metrics(data: np.ndarray, settle_time: float) -> Dict[str, object]:
    """Metrics dict ``{"settle_time", "samples", "pitch": {...}, "yaw": {...}}``.

    With no sample after ``settle_time`` (a run that failed early) every
    metric is ``None``.
    """
    return MetricsAccumulator(settle_time).update(data).result()


def format_table(metrics_by_run: Dict[str, Dict[str, object]]) -> str:
    """A plain-text table, one column per run; errors shown in degrees."""
    rows = [("rms_error", "RMS error [deg]", np.degrees), ("max_abs_error", "max |error| [deg]", np.degrees),
            ("iae", "IAE [deg s]", np.degrees), ("rms_voltage", "RMS sat(u) [V]", float),
            ("saturated_fraction", "time saturated [%]", lambda x: 100.0 * x),
            ("peak_abs_u", "peak |u| [V]", float),
            ("windup_fraction", "wound up [%]", lambda x: 100.0 * x),
            ("chatter", "chatter [V]", float)]
    names = list(metrics_by_run)
    settles = [m["settle_time"] for m in metrics_by_run.values()]
    header = ["metric (t >= %g s)" % settles[0] if len(set(settles)) == 1 else
              "metric (t >= " + " / ".join("%g s" % t for t in settles) + ")"]
    for name in names:
        header += [f"{name} pitch", f"{name} yaw"]
    lines = [header]
    for key, label, conv in rows:
        line = [label]
        for name in names:
            for axis in AXES:
                value = metrics_by_run[name][axis][key]
                line.append("-" if value is None else f"{conv(value):.4g}")
        lines.append(line)
    widths = [max(len(r[i]) for r in lines) for i in range(len(header))]
    text = []
    for i, r in enumerate(lines):
        text.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))))
        if i == 0:
            text.append("  ".join("-" * w for w in widths))
    return "\n".join(text)
