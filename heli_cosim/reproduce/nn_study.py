"""The joint NN study: the adaptation gain Γw and the σ-modification σ1
crossed over decades, with the node count and the width, on the setups where
the NN has work to do, run through the sweep engine on dask.

For each setup, one sweep over the grid with the NN on and one run with it
off; :func:`nn_table` joins them into one row per design and setup (the
columns of ``docs/reproduction/nn_study.csv``).  Nothing here formats text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from ..errors import Interrupted
from ..fmuset import FmuSet
from ..interrupts import pending
from ..scenario import derive, load_scenario
from ..sweep.execution import read_table, run_sweep
from ..sweep.report import number as _num
from ..sweep.spec import SweepSpec, expand_with_fmus
from .batch import quiet_summary_plots, row_verdict, s_max_of
from .config import NN_GRID

__all__ = ["GRID", "SETUPS", "Setup", "run_nn_study", "nn_table", "NnStudy", "COLUMNS"]

GRID = NN_GRID
# A setup: (scenario file, controller overrides, mismatched plant?)
Setup = Tuple[str, Dict[str, Any], bool]
SETUPS: Dict[str, Setup] = {"case1_corrected": ("paper_case1_corrected", {}, False),
                            "no_observer_nominal": ("paper_case1_corrected", {"use_observer": False}, False),
                            "no_observer_mismatch": ("paper_case1_corrected", {"use_observer": False}, True)}
COLUMNS = ("setup", "Gamma_w", "sigma_1", "nn_nodes", "nn_width", "status", "verdict", "rms_pitch_deg",
           "rms_yaw_deg", "rms_pitch_nn_off_deg", "rms_yaw_nn_off_deg", "verdict_nn_off", "reduction_pitch",
           "reduction_yaw", "peak_u_v", "saturated_pct", "chatter_v", "rms_nn_pitch", "rms_nn_yaw")


@dataclass
class NnStudy:
    rows: List[Dict[str, Any]]  # COLUMNS
    grid: Dict[str, List[Any]]
    setups: Dict[str, Setup]
    simulation: Dict[str, Any] = field(default_factory=dict)  # overlay of its runs' [simulation] ({}: the files')
    seconds: float = 0.0


def _setup(scenario_dir: Path, name: str, setup: Setup, mismatch: Mapping[str, float], nn: bool,
           simulation: Optional[Mapping[str, Any]] = None):
    """The base scenario of one setup, with the NN on or off."""
    file, controller, mismatched = setup
    return derive(load_scenario(Path(scenario_dir) / f"{file}.toml"), name=f"nn_study_{name}",
                  controller={**controller, "use_nn": nn}, plant=mismatch if mismatched else None,
                  simulation=simulation)


def run_nn_study(fmu_paths: Mapping[str, Path], scenario_dir: Path, mismatch: Mapping[str, float], out: Path,
                 grid: Optional[Dict[str, List[Any]]] = None,
                 setups: Union[None, List[str], Mapping[str, Setup]] = None, workers: Optional[int] = None,
                 log=print, simulation: Optional[Mapping[str, Any]] = None,
                 scheduler: Optional[str] = None) -> NnStudy:
    """Run every setup's grid with the NN on, and the NN off, on dask (a
    local cluster of ``workers``, or the one at ``scheduler``); the sweep
    folders land in ``out/<setup>_on_<hash>/`` and ``out/<setup>_off_<hash>/``
    (a rerun resumes).  ``setups``: names of :data:`SETUPS`, or ``{name: Setup}``;
    ``simulation``: an overlay of every run's ``[simulation]`` table."""
    import time
    started = time.perf_counter()
    grid = grid or GRID
    chosen: Dict[str, Setup] = (dict(setups) if isinstance(setups, Mapping)
                                else {s: SETUPS[s] for s in (setups or SETUPS)})
    tables, judge = {}, {}
    with FmuSet(fmu_paths) as fmus:
        for setup, definition in chosen.items():
            for nn in (True, False):
                base = _setup(scenario_dir, setup, definition, mismatch, nn, simulation)
                judge[setup] = (base.settle_time, s_max_of(base, fmus))
                spec = SweepSpec(name=f"{setup}_{'on' if nn else 'off'}", source=Path(scenario_dir) / "nn_study",
                                 base=base.data, base_dir=Path(scenario_dir), divergence_bound=2 * math.pi,
                                 grid=grid if nn else {}, samples=1, seed=0, distributions=[])
                runs = expand_with_fmus(spec, fmu_paths)
                # The folder is named by the experiment too: a changed design (new FMU defaults) is a
                # new sweep, and the old folder stays as it was instead of refusing the new one.
                folder = Path(out) / f"{spec.name}_{spec.fingerprint[:8]}"
                log(f"  NN study {spec.name}: {len(runs)} runs")
                with quiet_summary_plots():
                    summary = run_sweep(spec, runs, fmu_paths, folder, workers=workers, scheduler=scheduler,
                                        progress=False)
                if summary.get("interrupted"):
                    raise Interrupted(f"interrupted during the NN study ({folder} resumes); no report was written",
                                      pending() or 2)
                tables[setup, nn] = read_table(folder / "runs.csv")
    verdicts = {s: (lambda row, s=s: row_verdict(row, *judge[s]).kind) for s in chosen}
    return NnStudy(nn_table(tables, grid, list(chosen), verdicts), grid, chosen, dict(simulation or {}),
                   time.perf_counter() - started)


def _deg(v) -> Optional[float]:
    x = _num(v)
    return None if x is None else math.degrees(x)


def _worst(r, key: str, scale: float = 1.0) -> Optional[float]:
    """The larger axis' value of a metric (None when neither has one)."""
    values = [v for v in (_num(r.get(f"{a}_{key}")) for a in ("pitch", "yaw")) if v is not None]
    return scale * max(values) if values else None


def nn_table(tables, grid, setups, verdicts=None) -> List[Dict[str, Any]]:
    """One row per (setup, design): NN on against that setup's NN-off run.
    ``verdicts`` maps a setup to a function of a table row giving its verdict kind."""
    rows = []
    for setup in setups:
        judge = (verdicts or {}).get(setup, lambda row: row["status"])
        off = tables[setup, False][0]
        off_p = _deg(off["pitch_rms_error"]) if off["status"] == "ok" else None
        off_y = _deg(off["yaw_rms_error"]) if off["status"] == "ok" else None
        for r in tables[setup, True]:
            ok = r["status"] == "ok"
            p, y = (_deg(r["pitch_rms_error"]), _deg(r["yaw_rms_error"])) if ok else (None, None)
            rows.append({
                "setup": setup,
                "Gamma_w": float(r["controller.Gamma_w"]), "sigma_1": float(r["controller.sigma_1"]),
                "nn_nodes": int(float(r["controller.nn_nodes"])), "nn_width": float(r["controller.nn_width"]),
                "status": r["status"], "verdict": judge(r), "rms_pitch_deg": p, "rms_yaw_deg": y,
                "rms_pitch_nn_off_deg": off_p, "rms_yaw_nn_off_deg": off_y, "verdict_nn_off": judge(off),
                "reduction_pitch": None if p is None or not off_p else 1 - p / off_p,
                "reduction_yaw": None if y is None or not off_y else 1 - y / off_y,
                "peak_u_v": _worst(r, "peak_abs_u"),
                "saturated_pct": _worst(r, "saturated_fraction", 100.0), "chatter_v": _worst(r, "chatter"),
                "rms_nn_pitch": _num(r.get("pitch_rms_nn")), "rms_nn_yaw": _num(r.get("yaw_rms_nn")),
            })
    rows.sort(key=lambda r: (setups.index(r["setup"]), r["nn_nodes"], r["nn_width"], r["Gamma_w"], r["sigma_1"]))
    return rows
