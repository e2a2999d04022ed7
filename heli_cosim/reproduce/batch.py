"""Runs of derived scenarios through the sweep engine: one sweep folder per
batch, on dask (parallel), resumed by a rerun; and the verdict of a run
table's row.  The report's grid studies (margins, the crossed NN studies)
go through here; nothing here formats text.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..cluster import connect
from ..errors import InputError, Interrupted
from ..interrupts import pending
from ..master import COLUMNS, RunResult
from ..metrics import METRIC_UNITS
from ..names import S_MAX
from ..outcomes import RunStatus
from ..scenario import Scenario, check_overrides
from ..sweep.execution import CLUSTER_CONFIG, read_table, run_sweep
from ..sweep.report import number
from ..sweep.spec import Run, SweepSpec, scenario_key
from ..verdict import verdict

__all__ = ["run_batch", "row_metrics", "row_verdict", "shared_cluster", "quiet_summary_plots", "s_max_of",
           "DIVERGENCE_BOUND"]

DIVERGENCE_BOUND = 2 * math.pi  # [rad]: a full turn of pitch or yaw is not a flight any more


@contextlib.contextmanager
def quiet_summary_plots() -> Iterator[None]:
    """A grid study's sweeps have a grid group per design (up to 100), so the sweep
    summary's histogram legend outgrows its figure and matplotlib says so on every
    sweep; the summary's tables are what a reader of the folder uses."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="constrained_layout not applied")
        yield


@contextlib.contextmanager
def shared_cluster(workers: Optional[int]) -> Iterator[Optional[str]]:
    """One local dask cluster for every grid study of the report (the address
    of its scheduler), so that workers start, and extract the FMUs, once."""
    with connect(workers, None, CLUSTER_CONFIG) as client:
        yield client.scheduler.address


def s_max_of(scenario: Scenario, fmus) -> float:
    """The saturation bound [V] of a run of ``scenario``: its ``S_max``, else the controller FMU's."""
    value = scenario.controller.get(S_MAX)
    if value is None:
        value = fmus.file(scenario.controller_fmu).variables[S_MAX].start
    return float(value)


def run_batch(name: str, cases: Sequence[Tuple[Dict[str, Any], Scenario]], fmus, out: Path,
              workers: Optional[int] = None, scheduler: Optional[str] = None, log=print) -> List[Dict[str, str]]:
    """Run ``cases`` (``(values, scenario)`` pairs: the labels that identify
    the run in the table, and its derived scenario) as one sweep into
    ``out/<name>_<fingerprint>/`` and return the run table's rows in the
    order of ``cases``.  Every scenario is checked against the FMUs of
    ``fmus`` (a :class:`~heli_cosim.fmuset.FmuSet`) before anything runs;
    rows already in the folder's table are not run again."""
    problems: List[str] = []
    runs: List[Run] = []
    keys: List[str] = []
    columns: Dict[str, List[Any]] = {}
    for values, scenario in cases:
        try:
            check_overrides(scenario, fmus.sections(scenario.controller_fmu))
        except InputError as exc:
            problems += exc.problems
        key = scenario_key(scenario.data)
        keys.append(key)
        if key in (r.key for r in runs):  # the same run asked twice (e.g. where two grid lines cross): run once
            continue
        for k, v in values.items():
            if v not in columns.setdefault(k, []):
                columns[k].append(v)
        runs.append(Run(len(runs), key, dict(values), scenario.data,
                        str(scenario.source.parent if scenario.source else Path(".")),
                        f"{scenario.location} ({name} run {len(runs)})"))
    if problems:
        raise InputError(problems)
    spec = SweepSpec(name=name, source=Path(out) / name, base={"runs": [r.key for r in runs]}, base_dir=Path(out),
                     divergence_bound=DIVERGENCE_BOUND, grid=columns, samples=1, seed=0, distributions=[])
    folder = Path(out) / f"{name}_{spec.fingerprint[:8]}"
    log(f"  {name}: {len(runs)} runs on dask ({folder})")
    with quiet_summary_plots():
        summary = run_sweep(spec, runs, fmus.paths, folder, workers=workers, scheduler=scheduler, progress=False)
    if summary.get("interrupted"):
        raise Interrupted(f"interrupted during {name} ({folder} resumes); no report was written", pending() or 2)
    by_key = {r["key"]: r for r in read_table(folder / "runs.csv")}
    return [by_key[k] for k in keys]


def row_metrics(row: Mapping[str, str], settle_time: float) -> Dict[str, Any]:
    """A run table row's metrics in the shape of :func:`heli_cosim.metrics.compute_metrics`."""
    out: Dict[str, Any] = {"settle_time": settle_time}
    for axis in ("pitch", "yaw"):
        out[axis] = {k: number(row.get(f"{axis}_{k}")) for k in METRIC_UNITS}
    return out


def row_verdict(row: Mapping[str, str], settle_time: float, s_max: float):
    """The :class:`~heli_cosim.verdict.Verdict` of a run table row, as ``heli-cosim run`` would say it."""
    status = RunStatus.read(row["status"])
    result = RunResult(None, np.zeros(0, dtype=[(c, float) for c in COLUMNS]), status, row.get("error") or None,
                       0.0, 0)
    return verdict(result, row_metrics(row, settle_time), s_max)
