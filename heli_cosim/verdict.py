"""One sentence on a run, computed from it: it tracks, it saturates, it
chatters, it wound up, or how it ended early.  Pure function of a result,
its metrics and its S_max; ``heli-cosim run`` prints it and
``summary.json`` keeps it.

The kinds: a run that did not reach its stop time takes its
:class:`~heli_cosim.master.RunStatus` value (``diverged``, ``fmi_error``,
``interrupted``, ``failed``); a complete run is judged on its steady samples
(t >= settle time), the first that applies:

* ``wound_up``: |u| more than ``metrics.WINDUP_RATIO`` times sat(u) in more than half of them
  (:data:`WOUND_UP_SHARE`; the loop is lost, the voltage merely clipped);
* ``chatters``: the applied voltage jumps by more than
  :data:`CHATTER_SHARE` x S_max RMS from one recorded sample to the next
  (metrics ``chatter``): bang-bang-like switching that heats a rig's motors
  and wears its gears, whatever the tracking error;
* ``saturates``: the applied voltage sits at +-S_max in more than
  :data:`SATURATED_SHARE` of them: the design asks for more than the
  actuator gives and tracks only as far as the clipped voltage allows;
* ``tracks``: none of these.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Optional

from .master import RunResult
from .metrics import WINDUP_RATIO
from .outcomes import RunStatus

__all__ = ["Verdict", "verdict", "WOUND_UP_SHARE", "SATURATED_SHARE", "CHATTER_SHARE", "REPORT_SECTION"]

WOUND_UP_SHARE = 0.5  # of the steady samples (metrics.windup_fraction)
# Measured on rig-like plants (docs/reproduction.md, docs/sweeps/robustness_rig): designs that
# track keep the saturated share at or below 1.6 % and their chatter, driven by encoder steps and
# angle noise, at or below 8.2 V on 10 ms samples; voltages that switch bang-bang give 24-31 V.
SATURATED_SHARE = 0.02  # of the steady samples at +-S_max (metrics.saturated_fraction)
CHATTER_SHARE = 0.5  # x S_max: RMS sample-to-sample change of sat(u) (metrics.chatter); 12 V for 24 V
REPORT_SECTION = "docs/reproduction.md, section 1 (why the printed case 1 winds up)"
_ENDED = {RunStatus.DIVERGED: "diverged", RunStatus.FMI_ERROR: "fmi error", RunStatus.INTERRUPTED: "interrupted",
          RunStatus.FAILED: "failed", RunStatus.CRASHED: "crashed", RunStatus.PRUNED: "pruned"}


@dataclass(frozen=True)
class Verdict:
    """``kind``: ``tracks``, ``saturates``, ``chatters``, ``wound_up``, or the
    status of a run that ended early; ``text``: the sentence."""

    kind: str
    text: str

    def as_dict(self) -> Dict[str, str]:
        return asdict(self)


def _deg(x: Optional[float]) -> str:
    return "-" if x is None else f"{math.degrees(x):.3g}°"


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def verdict(result: RunResult, metrics: Dict[str, Any], s_max: float) -> Verdict:
    """The verdict of ``result`` with its ``metrics`` (from
    :mod:`heli_cosim.metrics`) and its saturation bound ``s_max`` [V]."""
    if result.status is not RunStatus.OK:
        return Verdict(result.status.value, f"{_ENDED[result.status]}: {result.error}")
    p, y = metrics["pitch"], metrics["yaw"]
    if p["rms_error"] is None:
        return Verdict(RunStatus.FAILED.value, "failed: no sample after the settle time: nothing to judge")
    settle = metrics["settle_time"]
    errors = f"RMS error {_deg(p['rms_error'])} pitch / {_deg(y['rms_error'])} yaw"
    peak = max(p["peak_abs_u"], y["peak_abs_u"])
    wound = max(p["windup_fraction"], y["windup_fraction"])
    if wound > WOUND_UP_SHARE:
        return Verdict("wound_up", f"wound up: |u| was more than {WINDUP_RATIO:g} times S_max = {s_max:g} V in {_pct(wound)} of "
                                   f"the samples after t = {settle:g} s (peak {peak:.3g} V); the applied voltage "
                                   f"stays bounded but the loop is lost ({errors}); see {REPORT_SECTION}")
    saturated = f"{_pct(p['saturated_fraction'])} / {_pct(y['saturated_fraction'])}"
    chatter = max(p["chatter"], y["chatter"])
    if chatter > CHATTER_SHARE * s_max:
        return Verdict("chatters", f"chatters: the applied voltage jumps by {p['chatter']:.3g} V / {y['chatter']:.3g} V "
                                   f"RMS (pitch / yaw) from one sample to the next after t = {settle:g} s (limit "
                                   f"{CHATTER_SHARE * s_max:.3g} V) and sits at ±{s_max:g} V in {saturated} of the "
                                   f"time, |u| up to {peak:.3g} V; {errors}")
    if max(p["saturated_fraction"], y["saturated_fraction"]) > SATURATED_SHARE:
        return Verdict("saturates", f"saturates: the applied voltage sits at ±{s_max:g} V in {saturated} of the "
                                    f"samples after t = {settle:g} s (limit {_pct(SATURATED_SHARE)}), |u| up to "
                                    f"{peak:.3g} V; {errors}")
    return Verdict("tracks", f"tracks: {errors}, max {_deg(p['max_abs_error'])} / {_deg(y['max_abs_error'])} after "
                             f"t = {settle:g} s, saturated {_pct(max(p['saturated_fraction'], y['saturated_fraction']))} "
                             f"of the time, chatter {chatter:.2g} V")
