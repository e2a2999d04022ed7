"""The joint NN study: the adaptation gain Γw and the σ-modification σ1
crossed over decades, with the node count and the width, on the setups where
the NN has work to do, run through the sweep engine on dask.

For each setup, one sweep over the grid with the NN on and one run with it
off; :func:`nn_table` joins them into one row per design and setup (the
columns of ``docs/reproduction/nn_study.csv``).  Nothing here formats text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

from ..scenario import derive, load_scenario
from ..sweep.report import number as _num

__all__ = ["GRID", "SETUPS", "run_nn_study", "nn_table", "NnStudy", "COLUMNS"]

GRID = {"controller.Gamma_w": [15.0, 150.0, 1500.0, 15000.0, 100000.0],
        "controller.sigma_1": [1e-5, 1e-4, 1e-3, 1e-2, 1e-1],
        "controller.nn_nodes": [32, 128],
        "controller.nn_width": [2.0, 4.0]}
# name: (scenario file, controller overrides, mismatched plant?)
SETUPS = {"case1_corrected": ("paper_case1_corrected", {}, False),
          "no_observer_nominal": ("paper_case1_corrected", {"use_observer": False}, False),
          "no_observer_mismatch": ("paper_case1_corrected", {"use_observer": False}, True)}
COLUMNS = ("setup", "Gamma_w", "sigma_1", "nn_nodes", "nn_width", "status", "rms_pitch_deg", "rms_yaw_deg",
           "rms_pitch_nn_off_deg", "rms_yaw_nn_off_deg", "reduction_pitch", "reduction_yaw", "peak_u_v",
           "rms_nn_pitch", "rms_nn_yaw")


@dataclass
class NnStudy:
    rows: List[Dict[str, Any]]  # COLUMNS
    grid: Dict[str, List[Any]]
    setups: Dict[str, Any]


def _setup(scenario_dir: Path, setup: str, mismatch: Mapping[str, float], nn: bool):
    """The base scenario of one setup, with the NN on or off."""
    file, controller, mismatched = SETUPS[setup]
    return derive(load_scenario(Path(scenario_dir) / f"{file}.toml"), name=f"nn_study_{setup}",
                  controller={**controller, "use_nn": nn}, plant=mismatch if mismatched else None)


def run_nn_study(fmu_paths: Mapping[str, Path], scenario_dir: Path, mismatch: Mapping[str, float], out: Path,
                 grid: Optional[Dict[str, List[Any]]] = None, setups=None, workers: Optional[int] = None,
                 log=print) -> NnStudy:
    """Run every setup's grid with the NN on, and the NN off, on a local dask
    cluster; the sweep folders land in ``out/<setup>/`` (a rerun resumes)."""
    from ..sweep.execution import read_table, run_sweep
    from ..sweep.spec import SweepSpec, expand_with_fmus
    grid = grid or GRID
    setups = list(setups or SETUPS)
    tables = {}
    for setup in setups:
        for nn in (True, False):
            base = _setup(scenario_dir, setup, mismatch, nn)
            spec = SweepSpec(name=f"{setup}_{'on' if nn else 'off'}", source=Path(scenario_dir) / "nn_study",
                             base=base.data, base_dir=Path(scenario_dir), divergence_bound=2 * math.pi,
                             grid=grid if nn else {}, samples=1, seed=0, distributions=[])
            runs = expand_with_fmus(spec, fmu_paths)
            folder = Path(out) / spec.name
            log(f"  NN study {spec.name}: {len(runs)} runs")
            summary = run_sweep(spec, runs, fmu_paths, folder, workers=workers, progress=False)
            if summary.get("interrupted"):
                from ..errors import Interrupted
                from ..interrupts import pending
                raise Interrupted(f"interrupted during the NN study ({folder} resumes); no report was written",
                                  pending() or 2)
            tables[setup, nn] = read_table(folder / "runs.csv")
    return NnStudy(nn_table(tables, grid, setups), grid, {s: SETUPS[s] for s in setups})


def _deg(v) -> Optional[float]:
    x = _num(v)
    return None if x is None else math.degrees(x)


def nn_table(tables, grid, setups) -> List[Dict[str, Any]]:
    """One row per (setup, design): NN on against that setup's NN-off run."""
    rows = []
    for setup in setups:
        off = tables[setup, False][0]
        off_p = _deg(off["pitch_rms_error"]) if off["status"] == "ok" else None
        off_y = _deg(off["yaw_rms_error"]) if off["status"] == "ok" else None
        for r in tables[setup, True]:
            ok = r["status"] == "ok"
            p, y = (_deg(r["pitch_rms_error"]), _deg(r["yaw_rms_error"])) if ok else (None, None)
            peak = [_num(r.get(f"{a}_peak_abs_u")) for a in ("pitch", "yaw")]
            rows.append({
                "setup": setup,
                "Gamma_w": float(r["controller.Gamma_w"]), "sigma_1": float(r["controller.sigma_1"]),
                "nn_nodes": int(float(r["controller.nn_nodes"])), "nn_width": float(r["controller.nn_width"]),
                "status": r["status"], "rms_pitch_deg": p, "rms_yaw_deg": y,
                "rms_pitch_nn_off_deg": off_p, "rms_yaw_nn_off_deg": off_y,
                "reduction_pitch": None if p is None or not off_p else 1 - p / off_p,
                "reduction_yaw": None if y is None or not off_y else 1 - y / off_y,
                "peak_u_v": max((x for x in peak if x is not None), default=None),
                "rms_nn_pitch": _num(r.get("pitch_rms_nn")), "rms_nn_yaw": _num(r.get("yaw_rms_nn")),
            })
    rows.sort(key=lambda r: (setups.index(r["setup"]), r["nn_nodes"], r["nn_width"], r["Gamma_w"], r["sigma_1"]))
    return rows
