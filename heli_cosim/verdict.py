"""One sentence on a run, computed from it: it tracks, it wound up, it
diverged, it failed, or it was stopped.  Pure function of a result and its
metrics; ``heli-cosim run`` prints it and ``summary.json`` keeps it."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Optional

from .master import RunResult, RunStatus

__all__ = ["Verdict", "verdict", "WOUND_UP_SHARE", "REPORT_SECTION"]

WOUND_UP_SHARE = 0.5  # a run is wound up when more than half its samples are (metrics.windup_fraction)
REPORT_SECTION = "docs/reproduction.md, section 1 (why the printed case 1 winds up)"


@dataclass(frozen=True)
class Verdict:
    """``kind`` is ``tracks``, ``wound_up``, ``diverged``, ``failed`` or ``stopped``."""

    kind: str
    text: str

    def as_dict(self) -> Dict[str, str]:
        return asdict(self)


def _deg(x: Optional[float]) -> str:
    return "-" if x is None else f"{math.degrees(x):.3g}°"


def verdict(result: RunResult, metrics: Dict[str, Any], s_max: Optional[float] = None) -> Verdict:
    """The verdict of ``result`` with its ``metrics`` (from :mod:`heli_cosim.metrics`)."""
    if result.status is RunStatus.DIVERGED:
        return Verdict("diverged", f"diverged: {result.error}")
    if result.status is RunStatus.INTERRUPTED:
        return Verdict("stopped", f"stopped: {result.error}")
    if result.status is RunStatus.FMI_ERROR:
        return Verdict("failed", f"failed: {result.error}")
    p, y = metrics["pitch"], metrics["yaw"]
    if p["rms_error"] is None:
        return Verdict("failed", "no sample after the settle time: nothing to judge")
    settle = metrics["settle_time"]
    wound = max(p["windup_fraction"], y["windup_fraction"])
    if wound > WOUND_UP_SHARE:
        peak = max(p["peak_abs_u"], y["peak_abs_u"])
        bound = f"S_max = {s_max:g} V" if s_max else "the applied voltage"
        return Verdict("wound_up", f"wound up: |u| was more than ten times {bound} in {100 * wound:.0f} % of the "
                                   f"samples after t = {settle:g} s (peak {peak:.3g} V); the applied voltage stays "
                                   f"bounded but the loop is lost (RMS error {_deg(p['rms_error'])} / "
                                   f"{_deg(y['rms_error'])}); see {REPORT_SECTION}")
    sat = max(p["saturated_fraction"], y["saturated_fraction"])
    return Verdict("tracks", f"tracks: RMS error {_deg(p['rms_error'])} pitch / {_deg(y['rms_error'])} yaw, "
                             f"max {_deg(p['max_abs_error'])} / {_deg(y['max_abs_error'])} after t = {settle:g} s, "
                             f"saturated {100 * sat:.3g} % of the time")
