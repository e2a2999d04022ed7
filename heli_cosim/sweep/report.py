"""A sweep's summary: success rate, percentiles of the steady RMS errors per
grid group, the worst runs, the most influential sampled parameter; written
as ``summary.json``, ``summary.md`` and two figures.  Pure statistics on the
run table; nothing here runs a simulation."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ..fileio import write_text
from .spec import SweepSpec

__all__ = ["summarize", "write_summary", "render_markdown", "group_label", "number", "SUMMARY_NAME",
           "SUMMARY_MD"]

SUMMARY_NAME, SUMMARY_MD = "summary.json", "summary.md"
_PERCENTILES = (5, 50, 95, 100)


def number(v) -> Optional[float]:
    """A table cell as a finite float, or None."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _deg(v) -> Optional[float]:
    x = number(v)
    return None if x is None else math.degrees(x)


def group_label(row: Dict[str, str], grid_keys: Sequence[str]) -> str:
    """The grid group of a row, e.g. ``controller.use_observer = True``."""
    return ", ".join(f"{k} = {row.get(k)}" for k in grid_keys) or "all runs"


def _group_stats(members: List[Dict[str, str]]) -> Dict[str, Any]:
    ok = [r for r in members if r["status"] == "ok"]
    g: Dict[str, Any] = {"runs": len(members), "ok": len(ok), "success_rate": len(ok) / len(members)}
    for axis in ("pitch", "yaw"):
        vals = np.degrees([number(r[f"{axis}_rms_error"]) for r in ok if number(r[f"{axis}_rms_error"]) is not None])
        g[f"{axis}_rms_error_deg"] = ({f"p{p}": float(np.percentile(vals, p)) for p in _PERCENTILES}
                                      if len(vals) else None)
    for key, scale in (("saturated_fraction", 100.0), ("chatter", 1.0)):
        vals = [max(number(r[f"{a}_{key}"]) or 0.0 for a in ("pitch", "yaw")) for r in ok
                if all(number(r.get(f"{a}_{key}")) is not None for a in ("pitch", "yaw"))]
        g["saturated_pct" if key == "saturated_fraction" else "chatter_v"] = (
            {f"p{p}": scale * float(np.percentile(vals, p)) for p in _PERCENTILES} if vals else None)
    return g


def _most_influential(spec: SweepSpec, rows: List[Dict[str, str]], grid_keys) -> Optional[Dict[str, Any]]:
    """The sampled parameter that best explains the pitch RMS error: |Pearson r|
    between the parameter and log10(error) with each grid group's mean log
    error removed, so that a grid key (observer on / off) does not mask it."""
    ok = [r for r in rows if r["status"] == "ok" and (number(r["pitch_rms_error"]) or 0) > 0]
    logs = np.log10([number(r["pitch_rms_error"]) for r in ok]) if ok else np.zeros(0)
    labels = [group_label(r, grid_keys) for r in ok]
    means = {lab: float(np.mean([v for v, l in zip(logs, labels) if l == lab])) for lab in set(labels)}
    y = np.array([v - means[l] for v, l in zip(logs, labels)])
    best = None
    sampled = [d.path for d in spec.distributions] + [f"plant.{n}" for n in (spec.plants.sampled if spec.plants else [])]
    for name in sampled:
        x = np.array([number(r.get(name)) for r in ok], dtype=float)
        keep = np.isfinite(x) & np.isfinite(y)
        if keep.sum() >= 3 and np.ptp(x[keep]) > 0 and np.ptp(y[keep]) > 0:
            r_xy = float(np.corrcoef(x[keep], y[keep])[0, 1])
            if best is None or abs(r_xy) > abs(best[1]):
                best = (name, r_xy)
    return None if best is None else {"parameter": best[0], "pearson_r_pitch_rms": best[1]}


def summarize(spec: SweepSpec, rows: List[Dict[str, str]], value_columns: Sequence[str]) -> Dict[str, Any]:
    """Success rate, percentiles of the steady RMS errors [deg] per grid group,
    the worst runs, and the most influential sampled parameter."""
    grid_keys = list(spec.grid)
    groups: Dict[str, List[Dict[str, str]]] = {}
    for r in rows:
        groups.setdefault(group_label(r, grid_keys), []).append(r)
    out: Dict[str, Any] = {"sweep": spec.name, "grid_keys": grid_keys, "runs": len(rows),
                           "ok": sum(r["status"] == "ok" for r in rows),
                           "statuses": {s: sum(r["status"] == s for r in rows)
                                        for s in sorted({r["status"] for r in rows})},
                           "groups": {label: _group_stats(members) for label, members in groups.items()}}
    out["success_rate"] = out["ok"] / len(rows) if rows else None

    def badness(r):
        if r["status"] != "ok":
            return math.inf
        return max(number(r["pitch_rms_error"]) or 0.0, number(r["yaw_rms_error"]) or 0.0)
    worst = sorted(rows, key=badness, reverse=True)[:5]
    out["worst_runs"] = [{"index": int(r["index"]), "key": r["key"], "status": r["status"],
                          "error": r["error"], "pitch_rms_error_deg": _deg(r["pitch_rms_error"]),
                          "yaw_rms_error_deg": _deg(r["yaw_rms_error"]),
                          **{c: r.get(c) for c in value_columns}} for r in worst]
    out["most_influential"] = _most_influential(spec, rows, grid_keys)
    return out


def render_markdown(summary: Dict[str, Any]) -> str:
    """``summary.md``: the summary as tables."""
    lines = [f"# Sweep {summary['sweep']}", "",
             f"{summary['runs']} runs, {summary['ok']} ok ({100 * (summary['success_rate'] or 0):.1f} %); "
             + ", ".join(f"{k}: {v}" for k, v in summary["statuses"].items()), "",
             "| group | runs | ok | pitch RMS error p5 / p50 / p95 / max [deg] | yaw RMS error p5 / p50 / p95 / max [deg] "
             "| saturated p50 / p95 / max [%] | chatter p50 / p95 / max [V] |",
             "|---|---|---|---|---|---|---|"]
    for label, g in summary["groups"].items():
        cells = []
        for key, picks in (("pitch_rms_error_deg", ("p5", "p50", "p95", "p100")),
                           ("yaw_rms_error_deg", ("p5", "p50", "p95", "p100")),
                           ("saturated_pct", ("p50", "p95", "p100")), ("chatter_v", ("p50", "p95", "p100"))):
            p = g.get(key)
            cells.append("-" if p is None else " / ".join(f"{p[k]:.3g}" for k in picks))
        lines.append(f"| {label} | {g['runs']} | {g['ok']} | " + " | ".join(cells) + " |")
    mi = summary["most_influential"]
    if mi:
        lines += ["", f"Most influential sampled parameter on the pitch RMS error: `{mi['parameter']}` "
                      f"(Pearson r = {mi['pearson_r_pitch_rms']:.2f})."]
    lines += ["", "Worst runs:", "", "| index | status | pitch RMS [deg] | yaw RMS [deg] | error |", "|---|---|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.3g}"  # noqa: E731
    for w in summary["worst_runs"]:
        lines.append(f"| {w['index']} | {w['status']} | {fmt(w['pitch_rms_error_deg'])} | "
                     f"{fmt(w['yaw_rms_error_deg'])} | {w['error'][:90].replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def write_summary(out: Path, summary: Dict[str, Any], rows: List[Dict[str, str]]) -> None:
    """``summary.json``, ``summary.md`` and the figures, each written atomically."""
    from ..plots import plot_sweep_distribution, plot_sweep_influence  # heavy
    write_text(out / SUMMARY_NAME, json.dumps(summary, indent=2))
    write_text(out / SUMMARY_MD, render_markdown(summary))
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return
    grid_keys, labels = summary["grid_keys"], list(summary["groups"])
    errors = {axis: {label: np.degrees([number(r[f"{axis}_rms_error"]) for r in ok
                                        if group_label(r, grid_keys) == label]) for label in labels}
              for axis in ("pitch", "yaw")}
    plot_sweep_distribution(errors, out / "rms_distribution.png")
    mi = summary["most_influential"]
    if mi:
        points = {label: ([number(r.get(mi["parameter"])) for r in ok if group_label(r, grid_keys) == label],
                          errors["pitch"][label]) for label in labels}
        plot_sweep_influence(points, mi["parameter"], mi["pearson_r_pitch_rms"], out / "error_vs_parameter.png")
