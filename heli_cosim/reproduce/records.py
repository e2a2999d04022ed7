"""The typed records a reproduction study returns: one closed-loop run
(:class:`Row`), the paper's claims checked on a pair of runs
(:class:`Claims`), and one record per study.  Plain data; nothing here runs
a simulation or writes a file."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..master import RunResult
from ..verdict import verdict

__all__ = ["Row", "Claims", "PaperCases", "ScanEntry", "Scan", "AblationEntry", "NnEntry", "BeyondEntry",
           "GainShares", "NnEvidence", "NnCosts", "Design", "FanStudy", "MarginCell", "MarginLine", "Margins",
           "QuanserStudy", "Reproduction", "CLAIM_RMS_DEG", "CLAIM_RATIO", "RIG_RMS_DEG"]

CLAIM_RMS_DEG = 0.01  # steady RMS error on both axes after the settle time [deg]
CLAIM_RATIO = 5.0  # case 1 at least this much better than case 2 on both axes
# A design "tracks" a rig-like plant when its verdict is "tracks" (bounded, saturated <= 2 %,
# no chatter, not wound up) and its steady RMS error is at most this on both axes [deg]: the
# rig target of scenarios/tuning/nn_rig.toml, about twice the pitch encoder's resolution.
RIG_RMS_DEG = 0.2
AXES = ("pitch", "yaw")


@dataclass
class Row:
    """One closed-loop run of the reproduction: what was run and what it gave."""

    label: str
    scenario: str
    controller: str
    changes: str
    result: RunResult
    metrics: Dict[str, Any]
    s_max: float = float("nan")  # [V] the run's saturation bound

    def rms_deg(self, axis: str) -> Optional[float]:
        v = self.metrics[axis]["rms_error"]
        return None if v is None else math.degrees(v)

    def max_deg(self, axis: str) -> Optional[float]:
        v = self.metrics[axis]["max_abs_error"]
        return None if v is None else math.degrees(v)

    @property
    def max_sat(self) -> float:
        """Largest |sat(u)| of the run [V]."""
        d = self.result.data
        return float(max(np.abs(d["Vp"]).max(), np.abs(d["Vy"]).max())) if len(d) else 0.0

    @property
    def peak_u(self) -> float:
        """Largest |u| before saturation [V]."""
        d = self.result.data
        return float(max(np.abs(d["u_pitch"]).max(), np.abs(d["u_yaw"]).max())) if len(d) else float("nan")

    def steady(self, axis: str) -> float:
        """Steady RMS error [deg]; a run that did not finish counts as infinite."""
        v = self.rms_deg(axis)
        return math.inf if (v is None or not self.result.complete) else v

    @property
    def verdict(self):
        """The run's :class:`~heli_cosim.verdict.Verdict` (tracks, saturates, chatters, ...)."""
        return verdict(self.result, self.metrics, self.s_max)

    def worst(self, key: str) -> Optional[float]:
        """The larger of the two axes' steady metric ``key`` (e.g. ``chatter``,
        ``saturated_fraction``); None without steady samples."""
        values = [self.metrics[a][key] for a in AXES]
        return None if any(v is None for v in values) else float(max(values))


@dataclass(frozen=True)
class Claims:
    """The qualitative claims of the paper's Sec. 4 on a (case 1, case 2) pair."""

    steady: bool  # case 1 steady RMS <= CLAIM_RMS_DEG on both axes
    bounded: bool  # |sat(u)| <= S_max in both cases
    better: bool  # case 1 at least CLAIM_RATIO times better than case 2 on both axes
    complete: bool  # case 1 ran to its stop time

    @property
    def all(self) -> bool:
        return self.steady and self.bounded and self.better and self.complete


@dataclass
class PaperCases:
    case1: Row
    case2: Row
    claims: Claims


@dataclass
class ScanEntry:
    """One value of one design parameter, on both cases."""

    label: str  # the parameter, e.g. "gamma"
    value: float
    printed: float
    case1: Row
    case2: Row
    claims: Claims


@dataclass
class Scan:
    entries: List[ScanEntry]
    best: Optional[ScanEntry]  # the passing value closest to the printed one, in ratio
    changed: Dict[str, float]  # the controller overrides of that change (empty when none passes)


@dataclass
class AblationEntry:
    params: str  # "printed" or "changed"
    plant: str  # "nominal" or "mismatch"
    observer: bool
    nn: bool
    row: Row


@dataclass
class NnEntry:
    key: str  # the NN parameter changed, or "default"
    value: Optional[float]
    on: Row
    off: Row

    def reduction(self, axis: str) -> Optional[float]:
        """1 - (error with the NN) / (error without it); None when a run failed."""
        a, b = self.on.steady(axis), self.off.steady(axis)
        return 1 - a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else None


@dataclass(frozen=True)
class Design:
    """A controller design as the report runs it: the controller FMU and the
    ``[controller]`` overlay, read at run time from the one place that holds it."""

    key: str  # "printed", "gamma", "nn_ideal", "nn_rig", "lqri_ideal", "lqri_rig"
    label: str  # e.g. "NN printed"
    controller_fmu: str
    controller: Dict[str, Any]
    source: str  # where the values come from, e.g. "scenarios/paper_case1.toml [controller]"
    description: str = ""  # that file's own description (a tuning file's says what it tuned for)

    @property
    def lqri(self) -> bool:
        return self.controller_fmu != "HeliController"


@dataclass
class BeyondEntry:
    """One shipped scenario, run with each design (by :attr:`Design.key`)."""

    scenario: str
    rows: Dict[str, Row]


@dataclass
class FanStudy:
    """The paper's Sec. 5 on the rig-like plant (``rig_fan.toml``): one design,
    observer on (Fig. 5) against observer off (Fig. 6)."""

    design: Design
    observer_on: Row
    observer_off: Row


@dataclass(frozen=True)
class MarginCell:
    """One run of a margin line: its verdict and metrics (errors in degrees)."""

    value: float  # the lag [s] or the noise level [rad]
    status: str  # RunStatus value
    kind: str  # verdict kind
    rms_deg: Tuple[Optional[float], Optional[float]]  # pitch, yaw
    saturated: Optional[float]  # larger axis' saturated share
    chatter: Optional[float]  # [V], larger axis

    @property
    def tracks(self) -> bool:
        """Verdict "tracks" and steady RMS <= RIG_RMS_DEG on both axes."""
        return self.kind == "tracks" and all(v is not None and v <= RIG_RMS_DEG for v in self.rms_deg)


@dataclass
class MarginLine:
    """One design on one grid line (``variable`` "lag" or "noise"), the other
    variable held at ``held``."""

    design: Design
    scenario: str
    variable: str
    held: float
    cells: List[MarginCell]

    @property
    def margin(self) -> Optional[float]:
        """The largest grid value up to which the design tracks at every grid
        value (None when it does not track at the smallest)."""
        best = None
        for c in sorted(self.cells, key=lambda c: c.value):
            if not c.tracks:
                break
            best = c.value
        return best

    @property
    def beyond(self) -> List[float]:
        """Grid values above the margin at which it tracks again (after a failure)."""
        m = self.margin
        return sorted(c.value for c in self.cells if c.tracks and (m is None or c.value > m))


@dataclass
class Margins:
    """The lag and noise margins of each design on the rig plant."""

    scenario: str  # the rig scenario, e.g. "rig_realism"
    lags: Tuple[float, ...]  # [s], at noise `lag_noise`
    lag_noise: float  # [rad]
    noises: Tuple[float, ...]  # [rad], at lag `noise_lag`
    noise_lag: float  # [s]
    stop_time: float  # [s] each run
    settle_time: float  # [s]
    lines: List[MarginLine]
    seconds: float = 0.0

    def line(self, design: str, variable: str) -> Optional[MarginLine]:
        return next((l for l in self.lines if l.design.key == design and l.variable == variable), None)


@dataclass
class QuanserStudy:
    """The classic Quanser 2-DOF rig (``quanser_2dof.toml``): the printed
    design with the Quanser nominal model, the Quanser tuned design, and the
    printed design on Table 1's plant under the same rig conditions."""

    printed: Row  # quanser_2dof.toml, the printed design (its nominal model kept)
    tuned: Row  # quanser_2dof.toml as shipped (its tuned design)
    printed_table1: Row  # rig_realism.toml, the printed design: Table 1's plant, the same sensors, lag, stops
    lags: List[MarginLine]  # printed and tuned on quanser_2dof.toml over thrust lags
    nominal: Dict[str, float]  # the Quanser nominal model (*_nom of the file)
    tuned_design: Dict[str, Any]  # the file's design keys
    shares_table1: "GainShares"  # at the printed gamma
    shares_quanser: "GainShares"  # at the printed gamma
    shares_quanser_tuned: "GainShares"  # at the file's gamma


@dataclass(frozen=True)
class GainShares:
    """Eigenvalues of P Pᵀ at θ = 0 for the controller's nominal model and the
    share λ / (λ + γ) of the commanded acceleration that reaches the plant."""

    gamma: float
    eigenvalues: Tuple[float, float]
    shares: Tuple[float, float]


@dataclass(frozen=True)
class NnEvidence:
    """RMS of the NN term and of the external disturbance after the settle time [rad/s²]."""

    nn: Tuple[float, float]
    disturbance: Tuple[float, float]


@dataclass
class NnCosts:
    """What the best NN design of the joint study costs, NN on against off."""

    setup: str
    design: Dict[str, Any]  # Gamma_w, sigma_1, nn_nodes, nn_width
    reduction: Tuple[Optional[float], Optional[float]]  # pitch, yaw in its setup
    sensors_on: Row  # sensor_realism.toml with the design
    sensors_off: Row
    hour: Row  # one hour with the design
    nn_rms_first: Tuple[float, float]  # RMS of the NN term over [settle, settle + 600 s] [rad/s2]
    nn_rms_last: Tuple[float, float]  # ... over the last 600 s


@dataclass
class Reproduction:
    """Everything the report states, measured."""

    cases: PaperCases
    scan: Scan
    ablation: List[AblationEntry]
    nn: List[NnEntry]
    nn_evidence: Optional[NnEvidence] = None
    nn_joint: Optional[Any] = None  # nn_study.NnStudy
    nn_costs: Optional[NnCosts] = None
    beyond: List[BeyondEntry] = field(default_factory=list)
    designs: List[Design] = field(default_factory=list)  # the designs of sections 5-7
    fan: Optional[FanStudy] = None
    margins: Optional[Margins] = None
    rig_nn: Optional[Any] = None  # nn_study.NnStudy on the rig setups
    quanser: Optional[QuanserStudy] = None
    config: Optional[Any] = None  # config.Config that ran
    timings: Dict[str, float] = field(default_factory=dict)  # [s] wall time of each study
    shares_printed: Optional[GainShares] = None
    shares_changed: Optional[GainShares] = None
    mismatch: Dict[str, float] = field(default_factory=dict)  # plant overrides of the mismatched plant
    nominal: Dict[str, float] = field(default_factory=dict)  # the controller's nominal model (Table 1), from the FMU
    s_max: float = float("nan")  # [V] the paper cases' saturation bound
    rows: List[Row] = field(default_factory=list)  # every run, in order
    seconds: float = 0.0
    figures: Dict[str, str] = field(default_factory=dict)
