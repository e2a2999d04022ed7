"""The studies of the reproduction report.  Each function runs closed loops
through :class:`Runner` and returns a typed record (:mod:`.records`); none
writes a file or formats text."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional

import numpy as np

from ..errors import Interrupted
from ..fmuset import FmuSet
from ..interrupts import pending
from ..metrics import compute_metrics
from ..names import DEFAULT_CONTROLLER, PHYSICAL_PARAMETERS, TABLE1_PARAMETERS
from ..scenario import derive, load_scenario
from ..tune.spec import load_tune
from .records import (AXES, CLAIM_RATIO, CLAIM_RMS_DEG, AblationEntry, BeyondEntry, Claims, Design, FanStudy,
                      GainShares, NnCosts, NnEntry, NnEvidence, PaperCases, QuanserStudy, Row, Scan, ScanEntry)

__all__ = ["Runner", "claims", "paper_cases", "parameter_scan", "ablation", "nn_study", "beyond", "nn_costs",
           "designs", "design", "quanser_design", "fan", "quanser", "nominal_of",
           "gain_shares", "nn_evidence", "nominal_model", "mismatch_plant", "SCAN", "printed", "NN_STUDY",
           "BEYOND", "FAN", "QUANSER", "RIG"]

# One parameter at a time: (label, controller keys it sets, candidate values).
SCAN = (
    ("gamma", ("gamma",), (0.05, 0.02, 0.01, 0.005)),
    ("F", ("F_pitch", "F_yaw"), (5.0, 2.0, 1.0, 30.0, 60.0)),
    ("k1", ("k1_pitch", "k1_yaw"), (5.0, 30.0)),
    ("k2", ("k2_pitch", "k2_yaw"), (10.0, 40.0)),
    ("Gamma_w", ("Gamma_w",), (1.5, 150.0)),
    ("sigma_1", ("sigma_1",), (0.01, 1.0)),
)
NN_STUDY = (("Gamma_w", (150.0, 1500.0)), ("nn_nodes", (8, 128)), ("nn_width", (1.0, 4.0)),
            ("nn_scale_angle", (0.1,)), ("sigma_1", (0.01,)))
# Every shipped scenario that states conditions only (no design): each design runs on each.
BEYOND = ("paper_references", "plant_mismatch", "step_setpoints", "sensor_realism", "gust", "rig_realism",
          "rig_steps", "rig_fan")
RIG, FAN, QUANSER = "rig_realism", "rig_fan", "quanser_2dof"



class Runner:
    """Runs named scenario files with controller / plant changes on one set of FMUs."""

    def __init__(self, fmus: FmuSet, scenario_dir: Path, log: Callable[[str], None],
                 simulation: Optional[Mapping[str, Any]] = None):
        self.fmus = fmus
        self.dir = Path(scenario_dir)
        self.log = log
        self.simulation = dict(simulation or {})  # every run's [simulation] overlay (a reduced report's)
        self.rows: List[Row] = []

    def run(self, label: str, scenario: str, controller: Optional[Mapping[str, Any]] = None,
            plant: Optional[Mapping[str, Any]] = None, lqri: bool = False,
            simulation: Optional[Mapping[str, Any]] = None, design: Optional[Design] = None) -> Row:
        """Run ``scenario`` (a file name without .toml) with ``design`` (its
        controller FMU and ``[controller]`` values), then the ``controller``
        and ``plant`` overlays; ``lqri`` selects HeliLQRI without a design."""
        simulation = {**self.simulation, **(simulation or {})}
        if design is not None:
            controller = {**design.controller, **(controller or {})}
        fmu = design.controller_fmu if design is not None else ("HeliLQRI" if lqri else None)
        changes = [] if design is None else [design.label]
        changes += [f"{k} = {v:g}" for k, v in simulation.items()]
        changes += [f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                    for k, v in (controller or {}).items() if design is None or k not in design.controller
                    or design.controller[k] != v]
        changes += [f"plant {k} = {v:g}" for k, v in (plant or {}).items()]
        sc = derive(load_scenario(self.dir / f"{scenario}.toml"), controller_fmu=fmu,
                    simulation=simulation, controller=controller, plant=plant)
        started = time.perf_counter()
        result = self.fmus.master(sc.controller_fmu).run(sc)
        if result.interrupted:  # a signal: stop the whole study, write no report
            raise Interrupted(f"{result.error}; no report was written", pending() or 2)
        row = Row(label, scenario, sc.controller_fmu, ", ".join(changes) or "printed",
                  result, compute_metrics(result.data, sc.settle_time), self.fmus.master(sc.controller_fmu).s_max(sc))
        self.rows.append(row)
        status = "" if result.complete else f" ({result.error})"
        self.log(f"  {label}: pitch {_fmt(row.rms_deg('pitch'))} deg, yaw {_fmt(row.rms_deg('yaw'))} deg RMS"
                 f"{status}  [{time.perf_counter() - started:.1f} s]")
        return row


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def claims(case1: Row, case2: Row) -> Claims:
    """The paper's qualitative claims on a (case 1, case 2) pair."""
    return Claims(steady=all(case1.steady(a) <= CLAIM_RMS_DEG for a in AXES),
                  bounded=all(r.max_sat <= r.s_max + 1e-12 for r in (case1, case2)),
                  better=all(case1.steady(a) * CLAIM_RATIO <= case2.steady(a) for a in AXES),
                  complete=case1.result.complete)


def nominal_model(fmus: FmuSet) -> Dict[str, float]:
    """Table 1 as the built controller FMU declares it (its ``*_nom`` start values)."""
    variables = fmus.file(DEFAULT_CONTROLLER).variables
    return {n: float(variables[f"{n}_nom"].start) for n in TABLE1_PARAMETERS}


def mismatch_plant(scenario_dir: Path) -> Dict[str, float]:
    """The mismatched plant of ``plant_mismatch.toml``: its [plant] values that
    change a physical parameter (initial states left out)."""
    plant = load_scenario(Path(scenario_dir) / "plant_mismatch.toml").plant
    return {k: v for k, v in plant.items() if k in TABLE1_PARAMETERS}


def gain_shares(nominal: Mapping[str, float], gamma: float) -> GainShares:
    """Eigenvalues of P Pᵀ at θ = 0 and the share λ / (λ + γ) along each."""
    mal2 = nominal["Ma"] * nominal["la"] ** 2
    jp, jy = nominal["Jp"] + mal2, nominal["Jy"] + mal2
    p = np.array([[nominal["Kpp"] / jp, nominal["Kpy"] / jp], [nominal["Kyp"] / jy, nominal["Kyy"] / jy]])
    lam = np.sort(np.linalg.eigvalsh(p @ p.T))
    share = lam / (lam + gamma)
    return GainShares(gamma, (float(lam[0]), float(lam[1])), (float(share[0]), float(share[1])))


def printed(runner: Runner, scan=SCAN) -> Dict[str, float]:
    """The paper's printed design by scan label (``gamma``, ``F``, ...), as
    ``paper_case1.toml`` (the printed design's one place outside the FMU) states it."""
    controller = load_scenario(runner.dir / "paper_case1.toml").controller
    return {label: float(controller[keys[0]]) for label, keys, _ in scan}


def paper_cases(runner: Runner) -> PaperCases:
    c1 = runner.run("case 1 (printed)", "paper_case1")
    c2 = runner.run("case 2 (printed)", "paper_case2")
    return PaperCases(c1, c2, claims(c1, c2))


def parameter_scan(runner: Runner, scan=None) -> Scan:
    """Each design parameter changed alone, on both cases; the smallest change passing every claim.
    ``scan``: (label, controller keys, values) triples (default :data:`SCAN`)."""
    scan = SCAN if scan is None else scan
    entries, design = [], printed(runner, scan)
    for label, keys, values in scan:
        for value in values:
            changes = {k: value for k in keys}
            a = runner.run(f"case 1, {label} = {value:g}", "paper_case1", changes)
            b = runner.run(f"case 2, {label} = {value:g}", "paper_case2", changes)
            entries.append(ScanEntry(label, value, design[label], a, b, claims(a, b)))
    passing = [e for e in entries if e.claims.all]
    best = min(passing, key=lambda e: abs(math.log10(e.value / e.printed))) if passing else None
    keys = {label: ks for label, ks, _ in scan}
    changed = {k: best.value for k in keys[best.label]} if best else {}
    return Scan(entries, best, changed)


def ablation(runner: Runner, changed: Mapping[str, float], mismatch: Mapping[str, float]) -> List[AblationEntry]:
    """Observer and NN on / off, nominal and mismatched plant, printed and changed parameters."""
    out = []
    for params_label, params in (("printed", {}), ("changed", dict(changed))):
        if params_label == "changed" and not changed:
            continue
        for plant_label, plant in (("nominal", {}), ("mismatch", dict(mismatch))):
            for obs in (True, False):
                for nn in (True, False):
                    ctrl = {**params, "use_observer": obs, "use_nn": nn}
                    r = runner.run(f"{params_label}, {plant_label}, observer {'on' if obs else 'off'}, "
                                   f"NN {'on' if nn else 'off'}", "paper_case1", ctrl, plant)
                    out.append(AblationEntry(params_label, plant_label, obs, nn, r))
    return out


def nn_study(runner: Runner, changed: Mapping[str, float], mismatch: Mapping[str, float]) -> List[NnEntry]:
    """One NN design parameter at a time, NN on against NN off (no observer, mismatched plant)."""
    out = []
    base = {**changed, "use_observer": False}
    for key, values in (("default", (None,)),) + NN_STUDY:
        for value in values:
            extra = {} if value is None else {key: value}
            name = f"NN study {key}{'' if value is None else f' = {value:g}'}"
            on = runner.run(f"{name} NN on", "paper_case1", {**base, **extra, "use_nn": True}, mismatch)
            off = runner.run(f"{name} NN off", "paper_case1", {**base, **extra, "use_nn": False}, mismatch)
            out.append(NnEntry(key, value, on, off))
    return out


def nn_evidence(row: Row, settle_time: float = 10.0) -> NnEvidence:
    """What the NN term amounts to in a run, against the external disturbance."""
    d = row.result.data
    steady = d["time"] >= settle_time
    rms = lambda x: float(np.sqrt(np.mean(x[steady] ** 2)))  # noqa: E731
    return NnEvidence((rms(d["nn_pitch"]), rms(d["nn_yaw"])), (rms(d["d_pitch"]), rms(d["d_yaw"])))


def design(scenario_dir: Path, key: str, label: str, file: str) -> Design:
    """The ``[controller]`` design of a scenario file (with its controller FMU)."""
    sc = load_scenario(Path(scenario_dir) / f"{file}.toml")
    return Design(key, label.format(**sc.controller), sc.controller_fmu, dict(sc.controller),
                  f"`scenarios/{file}.toml` [controller]", sc.description)


def _defaults(fmus: FmuSet, scenario_dir: Path, key: str, label: str, fmu: str, tuning: str) -> Design:
    """The controller FMU's defaults for every key that ``tuning/<tuning>.toml`` tunes."""
    spec = load_tune(Path(scenario_dir) / "tuning" / f"{tuning}.toml")
    variables = fmus.file(fmu).variables
    return Design(key, label, fmu, {k: float(variables[k].start) for x in spec.parameters for k in x.keys},
                  f"{fmu}'s defaults, for the keys `scenarios/tuning/{tuning}.toml` tunes", spec.description)


def designs(fmus: FmuSet, scenario_dir: Path) -> List[Design]:
    """The designs the report compares, each read from its one place: the
    printed one, γ = 0.02, the ideal-tuned NN and LQR+I designs, and the FMUs' defaults (the rig tunings' best)."""
    d = Path(scenario_dir)
    return [design(d, "printed", "NN printed", "paper_case1"),
            design(d, "gamma", "NN γ = {gamma:g}", "paper_case1_corrected"),
            design(d, "nn_ideal", "NN ideal-tuned", "ideal_tuned"),
            _defaults(fmus, d, "nn_rig", "NN defaults", DEFAULT_CONTROLLER, "nn_rig"),
            design(d, "lqri_ideal", "LQR+I ideal-tuned", "ideal_tuned_lqri"),
            _defaults(fmus, d, "lqri_rig", "LQR+I defaults", "HeliLQRI", "lqri_rig")]


def nominal_of(controller: Mapping[str, Any], fallback: Mapping[str, float]) -> Dict[str, float]:
    """The nominal model a ``[controller]`` table sets (``*_nom``), the rest from ``fallback``."""
    return {n: float(controller.get(f"{n}_nom", fallback[n])) for n in TABLE1_PARAMETERS}


def quanser_design(scenario_dir: Path) -> Design:
    """The Quanser rig's tuned design: ``quanser_2dof.toml``'s [controller]
    without its nominal model (which the file keeps for every design)."""
    sc = load_scenario(Path(scenario_dir) / f"{QUANSER}.toml")
    nominal = {f"{n}_nom" for n in TABLE1_PARAMETERS}
    return Design("quanser", "NN Quanser-tuned", sc.controller_fmu,
                  {k: v for k, v in sc.controller.items() if k not in nominal},
                  f"`scenarios/{QUANSER}.toml` [controller]")


def beyond(runner: Runner, designs_: List[Design], scenarios=BEYOND) -> List[BeyondEntry]:
    """Every shipped scenario that states conditions only, with every design passed explicitly."""
    return [BeyondEntry(sc, {d.key: runner.run(f"{sc}: {d.label}", sc, design=d) for d in designs_})
            for sc in scenarios]


def fan(runner: Runner, design_: Design) -> FanStudy:
    """The paper's Sec. 5 on the rig-like plant: ``rig_fan.toml``, observer on and off."""
    on = runner.run(f"{FAN}: {design_.label}, observer on", FAN, {"use_observer": True}, design=design_)
    off = runner.run(f"{FAN}: {design_.label}, observer off", FAN, {"use_observer": False}, design=design_)
    return FanStudy(design_, on, off)


def quanser(runner: Runner, printed_design: Design, printed_table1: Row, lags, nominal_table1: Mapping[str, float]
            ) -> QuanserStudy:
    """The printed design (with the Quanser nominal model) and the Quanser
    tuned design on ``quanser_2dof.toml``; ``printed_table1`` is the printed
    design on Table 1's plant under the same rig conditions; ``lags`` the
    margin lines on the Quanser rig (:func:`.rig.margins`)."""
    tuned = quanser_design(runner.dir)
    p = runner.run(f"{QUANSER}: {printed_design.label} (Quanser nominal model)", QUANSER, design=printed_design)
    t = runner.run(f"{QUANSER}: {tuned.label}", QUANSER, design=tuned)
    nominal = nominal_of(load_scenario(runner.dir / f"{QUANSER}.toml").controller, nominal_table1)
    gamma = float(printed_design.controller["gamma"])
    return QuanserStudy(p, t, printed_table1, list(lags), nominal, tuned.controller,
                        gain_shares(nominal_table1, gamma), gain_shares(nominal, gamma),
                        gain_shares(nominal, float(tuned.controller["gamma"])))


def nn_costs(runner: Runner, study, mismatch: Mapping[str, float], base: Design, hour_s: float = 3600.0):
    """The best design of the joint NN study (largest pitch reduction), and what
    it costs: sensor sensitivity (sensor_realism.toml, NN on and off), the
    NN term's drift over one hour (``hour_s``), its peak voltage (in the study
    table).  ``base``: the design the study's setups start from (γ = 0.02)."""
    rows = [r for r in study.rows if r["reduction_pitch"] is not None]
    if not rows:
        return None
    best = max(rows, key=lambda r: r["reduction_pitch"])
    _, setup_ctrl, mismatched = study.setups[best["setup"]]
    nn_design = {k: best[k] for k in ("Gamma_w", "sigma_1", "nn_nodes", "nn_width")}
    ctrl = {**setup_ctrl, **nn_design}
    plant = dict(mismatch) if mismatched else {}
    on = runner.run("NN cost: sensors, NN on", "sensor_realism", {**ctrl, "use_nn": True}, plant, design=base)
    off = runner.run("NN cost: sensors, NN off", "sensor_realism", {**ctrl, "use_nn": False}, plant, design=base)
    hour = runner.run("NN cost: one hour", "paper_case1", {**ctrl, "use_nn": True}, plant,
                      simulation={"stop_time": hour_s}, design=base)
    d = hour.result.data
    settle = hour.result.scenario.settle_time
    first = (d["time"] >= settle) & (d["time"] < settle + 600.0)
    last = d["time"] >= d["time"][-1] - 600.0 if len(d) else first
    rms = lambda x, m: float(np.sqrt(np.mean(x[m] ** 2))) if m.any() else math.nan  # noqa: E731
    return NnCosts(best["setup"], nn_design, (best["reduction_pitch"], best["reduction_yaw"]), on, off, hour,
                   (rms(d["nn_pitch"], first), rms(d["nn_yaw"], first)),
                   (rms(d["nn_pitch"], last), rms(d["nn_yaw"], last)))
