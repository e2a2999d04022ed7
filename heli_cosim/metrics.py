"""Tracking and effort metrics of a run (pure numpy on the recorded array).

Every metric is per axis (``pitch``: theta and Vp, ``yaw``: phi and Vy) and
uses the samples with ``time >= settle_time`` only:

* ``rms_error`` [rad]: root mean square of z1 = x1 - xd;
* ``max_abs_error`` [rad]: largest |z1|;
* ``iae`` [rad s]: integral of |z1| (rectangle rule at the recording interval);
* ``rms_voltage`` [V]: RMS of the applied input sat(u) (control effort);
* ``saturated_fraction`` [-]: share of samples with sat(u) != u;
* ``peak_abs_u`` [V]: largest |u| before saturation.

The recorded samples are every ``output_interval``, so metrics are computed
at that resolution.
"""

from __future__ import annotations

from typing import Dict

import numpy as np

__all__ = ["AXES", "compute_metrics", "METRIC_UNITS"]

AXES = {"pitch": ("e_pitch", "Vp", "u_pitch"), "yaw": ("e_yaw", "Vy", "u_yaw")}
METRIC_UNITS = {"rms_error": "rad", "max_abs_error": "rad", "iae": "rad.s",
                "rms_voltage": "V", "saturated_fraction": "1", "peak_abs_u": "V"}


def compute_metrics(data: np.ndarray, settle_time: float) -> Dict[str, object]:
    """Metrics dict ``{"settle_time", "samples", "pitch": {...}, "yaw": {...}}``.

    With no sample after ``settle_time`` (a run that failed early) every
    metric is ``None``.
    """
    t = data["time"]
    mask = t >= settle_time - 1e-12
    out: Dict[str, object] = {"settle_time": float(settle_time), "samples": int(mask.sum())}
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    for axis, (e_name, v_name, u_name) in AXES.items():
        if not mask.any():
            out[axis] = {k: None for k in METRIC_UNITS}
            continue
        e = data[e_name][mask]
        v = data[v_name][mask]
        u = data[u_name][mask]
        out[axis] = {
            "rms_error": float(np.sqrt(np.mean(e * e))),
            "max_abs_error": float(np.max(np.abs(e))),
            "iae": float(np.sum(np.abs(e)) * dt),
            "rms_voltage": float(np.sqrt(np.mean(v * v))),
            "saturated_fraction": float(np.mean(v != u)),
            "peak_abs_u": float(np.max(np.abs(u))),
        }
    return out


def format_table(metrics_by_run: Dict[str, Dict[str, object]]) -> str:
    """A plain-text table, one column per run; errors shown in degrees."""
    rows = [("rms_error", "RMS error [deg]", np.degrees), ("max_abs_error", "max |error| [deg]", np.degrees),
            ("iae", "IAE [deg s]", np.degrees), ("rms_voltage", "RMS sat(u) [V]", float),
            ("saturated_fraction", "time saturated [%]", lambda x: 100.0 * x),
            ("peak_abs_u", "peak |u| [V]", float)]
    names = list(metrics_by_run)
    header = ["metric (t >= %g s)" % next(iter(metrics_by_run.values()))["settle_time"]]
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
