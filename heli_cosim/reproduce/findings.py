"""What the reproduction report concludes, section by section: typed records
computed from a :class:`~.records.Reproduction`, with every rule and
threshold that decides them.  No prose here: :mod:`.render` writes the words
and the tables from these records, and states a threshold only by printing
the constant defined here (or in :mod:`.records`, :mod:`heli_cosim.verdict`,
:mod:`heli_cosim.metrics`).

Each ``*_findings`` function is pure and cheap, so a test can build a record
by hand and check a rule without reading a sentence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

from ..metrics import WINDUP_RATIO
from .records import (AXES, Design, MarginCell, MarginLine, NnEntry, NnEvidence, Reproduction, Row, ScanEntry)

__all__ = ["STARVED_SHARE", "CASE2_TRACKS_DEG", "NN_EFFECT", "NN_HALVES", "SAME_DESIGN_RTOL", "CaseFindings",
           "case_findings", "ScanFindings", "scan_findings", "ablation_pairs", "NnFactorFindings",
           "nn_factor_findings", "SetupBest", "Region", "NnGridFindings", "nn_grid_findings", "region", "nn_drift",
           "not_landed", "same_design", "TunedAgainstTuned", "tuned_against_tuned", "DesignVerdicts", "DESIGN_ORDER",
           "design_verdicts", "run_lengths", "FanFindings", "fan_findings", "margin_category", "LargestMargin",
           "largest_margin", "MarginFindings", "margin_findings", "nn_effect", "nn_counts", "RigNnSetup", "OwnNn",
           "RigNnFindings", "rig_nn_findings", "PrintedLag", "QuanserFindings", "quanser_findings", "grid_runs",
           "rows_by_setup"]

# A share λ / (λ + γ) of the commanded acceleration below this on both axes: most of the
# command never reaches the plant (the observer has to carry the control and winds up).
STARVED_SHARE = 0.5
# Case 2 (no observer) is said to track within the voltage bound when its steady RMS error
# is below this on both axes [deg].
CASE2_TRACKS_DEG = 10.0
# A relative change of the steady error smaller than this is no measurable effect of the NN;
# a pitch reduction of at least this counts as help, an increase of more than this as harm.
NN_EFFECT = 0.1
# A reduction of at least this: the NN halves the error.
NN_HALVES = 0.5
# Two designs with values equal to this relative tolerance are the same design.
SAME_DESIGN_RTOL = 1e-9


# -- 1. the paper's cases ----------------------------------------------------------------
@dataclass(frozen=True)
class CaseFindings:
    """Section 1: what the printed design's two cases show."""

    case1_better: bool  # case 1's steady RMS error below case 2's on both axes
    wound_up: bool  # case 1's |u| grew past WINDUP_RATIO x S_max
    starved: bool  # wound up, and the printed gamma passes less than STARVED_SHARE on both axes
    case2_tracks: bool  # case 2 ran to the end within S_max, below CASE2_TRACKS_DEG on both axes


def case_findings(rep: Reproduction) -> CaseFindings:
    c1, c2 = rep.cases.case1, rep.cases.case2
    wound_up = c1.peak_u > WINDUP_RATIO * rep.s_max
    return CaseFindings(
        case1_better=all(c1.steady(a) < c2.steady(a) for a in AXES),
        wound_up=wound_up,
        starved=max(rep.shares_printed.shares) < STARVED_SHARE and wound_up,
        case2_tracks=(c2.result.complete and c2.max_sat < rep.s_max
                      and max(c2.steady(a) for a in AXES) < CASE2_TRACKS_DEG))


# -- 2. the scan ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ScanFindings:
    """Section 2: the smallest single change that reproduces every claim, if any."""

    best: Optional[ScanEntry]
    worse_by: Tuple[float, float]  # case 2's steady error over case 1's, per axis (with ``best``)
    gamma_explains: bool  # the change is gamma, and it lifts both shares above the printed ones


def scan_findings(rep: Reproduction) -> ScanFindings:
    best = rep.scan.best
    if best is None:
        return ScanFindings(None, (math.nan, math.nan), False)
    a, b = best.case1, best.case2
    sc = rep.shares_changed
    return ScanFindings(best, tuple(b.steady(x) / a.steady(x) for x in AXES),
                        best.label == "gamma" and sc is not None
                        and min(sc.shares) > max(rep.shares_printed.shares))


# -- 3. ablation ---------------------------------------------------------------------------
def ablation_pairs(rep: Reproduction) -> List[Tuple[str, bool, Row, Row]]:
    """(plant, observer, NN on, NN off) with the changed parameters; none without a passing change."""
    if not rep.scan.changed:
        return []
    by = {(e.params, e.plant, e.observer, e.nn): e.row for e in rep.ablation}
    return [(pl, obs, by["changed", pl, obs, True], by["changed", pl, obs, False])
            for pl in ("nominal", "mismatch") for obs in (True, False)]


# -- 4a. the NN, one factor at a time ------------------------------------------------------
@dataclass(frozen=True)
class NnFactorFindings:
    """Section 4a: the largest pitch reduction of the one-factor study."""

    default_reduction: float  # the default design's pitch reduction (0 when unmeasured)
    best: Optional[NnEntry]  # None: no entry completed on both sides
    helps: bool  # the best reduction exceeds NN_EFFECT
    evidence: Optional[NnEvidence]  # why not (with ``helps`` False)
    share_of_disturbance: Tuple[float, float]  # the NN term's RMS over the disturbance's, per axis


def nn_factor_findings(rep: Reproduction) -> NnFactorFindings:
    measured = [e for e in rep.nn if e.reduction("pitch") is not None]
    if not measured:
        return NnFactorFindings(0.0, None, False, None, (math.nan, math.nan))
    best = max(measured, key=lambda e: e.reduction("pitch"))
    helps = best.reduction("pitch") > NN_EFFECT
    ev = None if helps else rep.nn_evidence
    shares = (math.nan, math.nan) if ev is None else tuple(ev.nn[i] / ev.disturbance[i] for i in range(2))
    return NnFactorFindings(rep.nn[0].reduction("pitch") or 0, best, helps, ev, shares)


# -- 4b / 6c. the crossed NN studies -------------------------------------------------------
def rows_by_setup(study, rows, keep_empty: bool = False) -> Iterator[Tuple[str, list]]:
    """(setup, its rows) of an NN study, in the study's order."""
    for setup in study.setups:
        mine = [r for r in rows if r["setup"] == setup]
        if mine or keep_empty:
            yield setup, mine


def _finished(rows) -> list:
    return [r for r in rows if r["reduction_pitch"] is not None]


def _best(rows) -> Optional[dict]:
    return max(rows, key=lambda r: r["reduction_pitch"]) if rows else None


def _median(rows) -> Optional[float]:
    return sorted(r["reduction_pitch"] for r in rows)[len(rows) // 2] if rows else None


@dataclass(frozen=True)
class Region:
    """Where in Γw × σ1 the NN halves the pitch error for one setup, and where it makes it worse."""

    setup: str
    finished: int
    halves: int  # designs with a pitch reduction of at least NN_HALVES
    gamma_from: Optional[float]  # the smallest Γw among them
    sigma_up_to: Optional[float]  # the largest σ1 among them
    in_box: int  # finished designs with Γw >= gamma_from and σ1 <= sigma_up_to
    best: Optional[float]  # the largest reduction (when none halves)
    worse: int  # designs more than NN_EFFECT worse
    worst_ratio: Optional[float]  # the worst of them, NN on over NN off


def region(setup: str, rows) -> Region:
    """The :class:`Region` of ``rows``, the finished rows of ``setup``."""
    if not rows:
        return Region(setup, 0, 0, None, None, 0, None, 0, None)
    half = [r for r in rows if r["reduction_pitch"] >= NN_HALVES]
    worse = [r for r in rows if r["reduction_pitch"] < -NN_EFFECT]
    g = sg = None
    box = 0
    if half:
        g, sg = min(r["Gamma_w"] for r in half), max(r["sigma_1"] for r in half)
        box = len([r for r in rows if r["Gamma_w"] >= g and r["sigma_1"] <= sg])
    return Region(setup, len(rows), len(half), g, sg, box,
                  None if half else max(r["reduction_pitch"] for r in rows), len(worse),
                  1 - min(r["reduction_pitch"] for r in worse) if worse else None)


@dataclass(frozen=True)
class SetupBest:
    """One setup of the crossed ideal-sensor study (4b)."""

    setup: str
    best: Optional[dict]  # the row with the largest pitch reduction
    large: int  # finished designs with a pitch reduction of at least NN_EFFECT
    finished: int
    failed: int


@dataclass(frozen=True)
class NnGridFindings:
    """Section 4b: the crossed NN study on ideal sensors."""

    setups: List[SetupBest]
    best: Optional[dict]  # over every design and setup
    median: Optional[float]
    regions: List[Region]
    failed: List[dict]  # the rows that diverged or failed

    @property
    def failed_ranges(self) -> Tuple[float, Tuple[float, float]]:
        """The smallest Γw of the failed rows, and their σ1 from smallest to largest."""
        return (min(r["Gamma_w"] for r in self.failed),
                (min(r["sigma_1"] for r in self.failed), max(r["sigma_1"] for r in self.failed)))


def nn_grid_findings(study) -> NnGridFindings:
    setups = []
    for setup, mine in rows_by_setup(study, study.rows, keep_empty=True):
        ok = _finished(mine)
        setups.append(SetupBest(setup, _best(ok), sum(r["reduction_pitch"] >= NN_EFFECT for r in ok), len(ok),
                                len(mine) - len(ok)))
    ok = _finished(study.rows)
    regions = [region(s, [r for r in ok if r["setup"] == s]) for s in study.setups] if ok else []
    return NnGridFindings(setups, _best(ok), _median(ok), regions,
                          [r for r in study.rows if r["reduction_pitch"] is None])


def nn_drift(costs) -> List[float]:
    """4c: the NN term's RMS over the last ten minutes of the hour over the first ten, per axis."""
    return [costs.nn_rms_last[i] / costs.nn_rms_first[i] if costs.nn_rms_first[i] > 0 else math.nan
            for i in range(2)]


# -- 5. every shipped scenario -------------------------------------------------------------
def same_design(a: Design, b: Design) -> bool:
    """The two designs set the same values on the keys they share, and share every key of ``a``."""
    return all(k in b.controller and math.isclose(float(v), float(b.controller[k]), rel_tol=SAME_DESIGN_RTOL)
               for k, v in a.controller.items())


def not_landed(designs: Sequence[Design]) -> List[Tuple[Design, Design]]:
    """(rig-tuned, ideal-tuned) pairs whose values are the same: the rig tuning is not in this build."""
    by = {d.key: d for d in designs}
    return [(by[new], by[old]) for new, old in (("nn_rig", "nn_ideal"), ("lqri_rig", "lqri_ideal"))
            if new in by and old in by and same_design(by[new], by[old])]


@dataclass(frozen=True)
class TunedAgainstTuned:
    """NN defaults against LQR+I defaults: the errors compared where both track (a
    wound-up loop's small error is no win), and where only one does."""

    scenarios: int
    both: List[str]  # both track
    nn_better: List[str]  # of those, the NN's steady error smaller on both axes
    lqri_better: List[str]  # the LQR+I's smaller on both axes
    only_nn: List[str]
    only_lqri: List[str]


def tuned_against_tuned(rep: Reproduction) -> Optional[TunedAgainstTuned]:
    pairs = [(e.scenario, e.rows["nn_rig"], e.rows["lqri_rig"]) for e in rep.beyond
             if "nn_rig" in e.rows and "lqri_rig" in e.rows]
    if not pairs:
        return None
    both = [(sc, t, q) for sc, t, q in pairs if t.verdict.kind == q.verdict.kind == "tracks"]
    return TunedAgainstTuned(
        len(pairs), [sc for sc, _, _ in both],
        [sc for sc, t, q in both if all(t.steady(a) < q.steady(a) for a in AXES)],
        [sc for sc, t, q in both if all(t.steady(a) > q.steady(a) for a in AXES)],
        [sc for sc, t, q in pairs if t.verdict.kind == "tracks" != q.verdict.kind],
        [sc for sc, t, q in pairs if q.verdict.kind == "tracks" != t.verdict.kind])


@dataclass(frozen=True)
class DesignVerdicts:
    """One design over every shipped scenario: where it tracks, and the other verdicts."""

    label: str
    tracks: int
    scenarios: int
    others: List[Tuple[str, List[str]]]  # (verdict kind, its scenarios), in the order first seen


DESIGN_ORDER = ("nn_rig", "lqri_rig", "nn_ideal", "lqri_ideal", "gamma", "printed")


def design_verdicts(rep: Reproduction) -> List[DesignVerdicts]:
    out = []
    for key in DESIGN_ORDER:
        rows = [(e.scenario, e.rows[key]) for e in rep.beyond if key in e.rows]
        if not rows:
            continue
        groups: Dict[str, List[str]] = {}
        for sc, r in rows:
            if r.verdict.kind != "tracks":
                groups.setdefault(r.verdict.kind, []).append(sc)
        out.append(DesignVerdicts(rows[0][1].label.split(": ")[-1],
                                  sum(r.verdict.kind == "tracks" for _, r in rows), len(rows), list(groups.items())))
    return out


def run_lengths(rows: Sequence[Row]) -> List[float]:
    """The distinct stop times of ``rows`` [s], ascending."""
    return sorted({r.result.scenario.stop_time for r in rows if r.result.scenario is not None})


# -- 6a. the fan ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FanFindings:
    """Section 6a: does the observer improve tracking under the fan (the paper's Sec. 5)?"""

    better: List[str]  # the axes on which the observer gives the smaller steady error
    claim: str  # "holds", "not_tracking" (lower error, no tracks verdict), "one_axis", "fails"


def fan_findings(rep: Reproduction) -> FanFindings:
    on, off = rep.fan.observer_on, rep.fan.observer_off
    better = [a for a in AXES if on.steady(a) < off.steady(a)]
    if len(better) == 2:
        claim = "holds" if on.verdict.kind == "tracks" else "not_tracking"
    else:
        claim = "one_axis" if better else "fails"
    return FanFindings(better, claim)


# -- 6b. margins ---------------------------------------------------------------------------
def margin_category(c: MarginCell) -> str:
    """A margin run in one word: ``tracks``, ``loose`` (tracks by the verdict, error above the rig
    target), ``saturates``, ``chatters``, ``wound_up``, or ``ended`` (did not finish)."""
    if c.tracks:
        return "tracks"
    if c.kind == "tracks":
        return "loose"
    return c.kind if c.kind in ("saturates", "chatters", "wound_up") else "ended"


@dataclass(frozen=True)
class LargestMargin:
    value: float
    designs: List[str]
    at_edge: bool  # the largest value searched


def largest_margin(lines: Sequence[MarginLine], largest_searched: float) -> Optional[LargestMargin]:
    with_margin = [l for l in lines if l.margin is not None]
    if not with_margin:
        return None
    top = max(l.margin for l in with_margin)
    return LargestMargin(top, [l.design.label for l in with_margin if l.margin == top],
                         math.isclose(top, largest_searched))


@dataclass(frozen=True)
class MarginFindings:
    """Section 6b: where each design tracks along the lag and the noise."""

    lag_lines: List[MarginLine]
    noise_lines: List[MarginLine]
    usual_length: float  # the most common run length of the report [s]
    shorter: bool  # the margin runs are shorter than that
    at_rig: Optional[List[str]]  # designs that track at the rig's own lag and noise (None: not in the grid)
    nowhere: List[str]  # designs that track nowhere in the grid
    largest_lag: Optional[LargestMargin]
    largest_noise: Optional[LargestMargin]
    ideal_at_zero: List[Tuple[str, MarginCell]]  # ideal-tuned designs that do not track at the smallest lag
    printed_nowhere: bool  # the printed design tracks at no lag of the grid


def margin_findings(rep: Reproduction) -> MarginFindings:
    m = rep.margins
    lag_lines = [l for l in m.lines if l.variable == "lag"]
    noise_lines = [l for l in m.lines if l.variable == "noise"]
    stops = [r.result.scenario.stop_time for r in rep.rows if r.result.scenario is not None]
    usual = max(set(stops), key=stops.count) if stops else 0.0
    at_rig = None
    if any(math.isclose(x, m.noise_lag) for x in m.lags):
        at_rig = [l.design.label for l in lag_lines
                  if any(c.tracks for c in l.cells if math.isclose(c.value, m.noise_lag))]
    ideal = []
    for l in lag_lines:
        if l.design.key in ("nn_ideal", "lqri_ideal"):
            zero = min(l.cells, key=lambda c: c.value)
            if not zero.tracks:
                ideal.append((l.design.label, zero))
    printed = next((l for l in lag_lines if l.design.key == "printed"), None)
    return MarginFindings(
        lag_lines, noise_lines, usual, m.stop_time < usual, at_rig,
        [l.design.label for l, n in zip(lag_lines, noise_lines) if not any(c.tracks for c in l.cells + n.cells)],
        largest_margin(lag_lines, max(m.lags)), largest_margin(noise_lines, max(m.noises)), ideal,
        printed is not None and printed.margin is None)


# -- 6c. the NN on the rig -----------------------------------------------------------------
def nn_effect(r: Mapping) -> str:
    """``diverged`` (did not finish), ``hurts`` (either axis' error more than NN_EFFECT worse, or the
    setup's verdict tracks without the NN and not with it), ``helps`` (pitch at least NN_EFFECT
    better, neither axis worse by more than NN_EFFECT), else ``neutral``."""
    if r["status"] != "ok" or r["reduction_pitch"] is None:
        return "diverged"
    worse_verdict = r.get("verdict_nn_off") == "tracks" and r.get("verdict") != "tracks"
    yaw = r["reduction_yaw"] if r["reduction_yaw"] is not None else 0.0
    if worse_verdict or min(r["reduction_pitch"], yaw) < -NN_EFFECT:
        return "hurts"
    return "helps" if r["reduction_pitch"] >= NN_EFFECT else "neutral"


def nn_counts(rows) -> Dict[str, int]:
    """Designs that help, hurt, make no measurable difference, or diverge (:func:`nn_effect`)."""
    out = {"helps": 0, "hurts": 0, "neutral": 0, "diverged": 0}
    for r in rows:
        out[nn_effect(r)] += 1
    return out


@dataclass(frozen=True)
class RigNnSetup:
    setup: str
    off: dict  # a row of the setup (its NN-off columns)
    best: Optional[dict]  # the row with the largest pitch reduction
    counts: Dict[str, int]


@dataclass(frozen=True)
class OwnNn:
    """The defaults' own NN on the rig: section 5's rig_realism run against the `rig` setup's NN off."""

    gamma_w: float
    sigma_1: float
    pitch_on: float  # [deg]
    pitch_off: float
    yaw_on: float
    yaw_off: float

    @property
    def reduction(self) -> float:
        return 1 - self.pitch_on / self.pitch_off


@dataclass(frozen=True)
class RigNnFindings:
    """Section 6c: the crossed NN study on the rig."""

    setups: List[RigNnSetup]
    best: Optional[dict]
    median: Optional[float]
    counts: Dict[str, int]
    regions: List[Region]
    own: Optional[OwnNn]
    ideal_best: Optional[float]  # 4b's largest pitch reduction, for comparison


def _own_nn(rep: Reproduction, study) -> Optional[OwnNn]:
    setup = study.setups.get("rig")
    run = next((e.rows.get("nn_rig") for e in rep.beyond if e.scenario == "rig_realism"), None)
    off = next((r for r in study.rows if r["setup"] == "rig"), None)
    if setup is None or run is None or off is None or off["rms_pitch_nn_off_deg"] is None:
        return None
    if "stop_time" in (study.simulation or {}) and study.simulation["stop_time"] != run.result.scenario.stop_time:
        return None  # runs of different lengths: no comparison
    if run.verdict.kind != "tracks" or not math.isfinite(run.steady("pitch")):
        return None
    own = setup[1]
    return OwnNn(float(own["Gamma_w"]), float(own["sigma_1"]), run.steady("pitch"), off["rms_pitch_nn_off_deg"],
                 run.steady("yaw"), off["rms_yaw_nn_off_deg"])


def rig_nn_findings(rep: Reproduction) -> RigNnFindings:
    study = rep.rig_nn
    setups = [RigNnSetup(setup, mine[0], _best(_finished(mine)), nn_counts(mine))
              for setup, mine in rows_by_setup(study, study.rows)]
    ok = _finished(study.rows)
    if not ok:
        return RigNnFindings(setups, None, None, nn_counts(study.rows), [], None, None)
    ideal_ok = _finished(rep.nn_joint.rows) if rep.nn_joint is not None else []
    return RigNnFindings(setups, _best(ok), _median(ok), nn_counts(study.rows),
                         [region(s, [r for r in ok if r["setup"] == s]) for s in study.setups], _own_nn(rep, study),
                         max(r["reduction_pitch"] for r in ideal_ok) if ideal_ok else None)


# -- 7. the Quanser rig --------------------------------------------------------------------
@dataclass(frozen=True)
class PrintedLag:
    """The printed design along the thrust lag on the Quanser rig."""

    outcome: str  # "fails_from" (tracks at the smallest lag, then not), "everywhere", "nowhere"
    margin: Optional[float]  # [s]
    cell: MarginCell  # the first failing cell, the largest lag (everywhere) or the smallest (nowhere)


@dataclass(frozen=True)
class QuanserFindings:
    """Section 7: the printed and the tuned design on a second rig."""

    eigenvalue_ratio: float  # the Quanser rig's smaller eigenvalue of P Pᵀ over Table 1's
    gamma_starves_table1_only: bool  # the printed gamma passes < STARVED_SHARE on Table 1, more on the Quanser rig
    printed_lag: Optional[PrintedLag]


def quanser_findings(rep: Reproduction) -> QuanserFindings:
    q = rep.quanser
    t1, qu = q.shares_table1, q.shares_quanser
    ratio = qu.eigenvalues[0] / t1.eigenvalues[0] if t1.eigenvalues[0] > 0 else math.inf
    printed = None
    pl = next((l for l in q.lags if l.design.key == "printed"), None)
    if pl is not None:
        cells = sorted(pl.cells, key=lambda c: c.value)
        fail = next((c for c in cells if not c.tracks), None)
        if cells and cells[0].tracks and fail is not None:
            printed = PrintedLag("fails_from", pl.margin, fail)
        elif cells and cells[0].tracks:
            printed = PrintedLag("everywhere", pl.margin, cells[-1])
        elif cells:
            printed = PrintedLag("nowhere", pl.margin, cells[0])
    return QuanserFindings(ratio, max(t1.shares) < STARVED_SHARE < min(qu.shares), printed)


# -- the whole report ----------------------------------------------------------------------
def grid_runs(rep: Reproduction) -> int:
    """The runs of the grid studies (4b, 6b, 6c, 7), each counted once."""
    n = sum(len(st.rows) + len(st.setups) for st in (rep.nn_joint, rep.rig_nn) if st is not None)
    if rep.margins is not None:
        n += len({(c.value, l.held, l.variable, l.design.key, l.scenario) for l in rep.margins.lines
                  for c in l.cells}) + sum(len(l.cells) for l in (rep.quanser.lags if rep.quanser else []))
    return n
