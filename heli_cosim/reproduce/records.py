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

__all__ = ["Row", "Claims", "PaperCases", "ScanEntry", "Scan", "AblationEntry", "NnEntry", "BeyondEntry",
           "GainShares", "NnEvidence", "NnCosts", "Reproduction", "CLAIM_RMS_DEG", "CLAIM_RATIO"]

CLAIM_RMS_DEG = 0.01  # steady RMS error on both axes after the settle time [deg]
CLAIM_RATIO = 5.0  # case 1 at least this much better than case 2 on both axes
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


@dataclass
class BeyondEntry:
    scenario: str
    printed: Row
    changed: Optional[Row]
    lqri: Row  # HeliLQRI with its defaults (the tuned baseline)
    tuned: Optional[Row] = None  # HeliController with its defaults (the tuned design)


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
    shares_printed: Optional[GainShares] = None
    shares_changed: Optional[GainShares] = None
    mismatch: Dict[str, float] = field(default_factory=dict)  # plant overrides of the mismatched plant
    nominal: Dict[str, float] = field(default_factory=dict)  # the controller's nominal model (Table 1), from the FMU
    s_max: float = float("nan")  # [V] the paper cases' saturation bound
    rows: List[Row] = field(default_factory=list)  # every run, in order
    seconds: float = 0.0
    figures: Dict[str, str] = field(default_factory=dict)
