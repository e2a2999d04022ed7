"""Running a sweep's runs on dask.distributed, and its run table.

:func:`run_sweep` executes runs on a dask cluster (a local one of process
workers by default, or any scheduler by address):

* the FMUs are sent to each worker once; a worker extracts and instantiates
  them once and reuses the instances across runs (``fmi2Reset``);
* at most one run is in flight per worker thread, so a worker that dies
  takes only its own run with it; that run is recorded as ``crashed``;
* failures are data: every run ends as a row of the table with its status
  (``ok``, ``failed``, ``diverged``, ``crashed``) and error message;
* the table is rewritten atomically as results arrive, and runs whose key is
  already in it are skipped, so an interrupted sweep resumes.
"""

from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

from ..fileio import write_text
from ..master import RunStatus
from ..metrics import METRIC_UNITS, compute_metrics
from ..names import CONTROLLER_FMUS, PLANT_FMU
from ..progress import Progress
from ..scenario import parse_scenario
from .spec import Run, SweepSpec

__all__ = ["run_sweep", "execute_run", "read_table", "write_table", "TABLE_NAME", "METRIC_COLUMNS",
           "SWEEP_STATUS"]

TABLE_NAME = "runs.csv"
METRIC_COLUMNS = [f"{axis}_{k}" for axis in ("pitch", "yaw") for k in METRIC_UNITS]
# A sweep table's status of a run, from how the master ended it.
SWEEP_STATUS = {RunStatus.OK: "ok", RunStatus.DIVERGED: "diverged", RunStatus.FMI_ERROR: "failed",
                RunStatus.INTERRUPTED: "failed"}

# -- on the worker ------------------------------------------------------------
_WORKER_FMUS: Dict[str, Any] = {}  # FmuSet per FMU content, created once per worker process


def _worker_master(fmu_blobs: Mapping[str, bytes], controller: str):
    """The worker's Master for ``controller``, created once per worker process,
    controller and FMU content."""
    import hashlib
    from ..fmuset import FmuSet
    digest = hashlib.sha256(fmu_blobs[controller] + fmu_blobs[PLANT_FMU]).hexdigest()
    fmus = _WORKER_FMUS.get(digest)
    if fmus is None:
        fmus = _WORKER_FMUS[digest] = FmuSet.from_blobs({n: fmu_blobs[n] for n in (controller, PLANT_FMU)})
    return fmus.master(controller)


def execute_run(fmu_blobs: Mapping[str, bytes], run: Dict[str, Any]) -> Dict[str, Any]:
    """Run one sweep run on this worker; always returns a result row.  A
    diverging run's numeric overflow is its status, not a printed warning."""
    import warnings
    import numpy as np
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _execute_run(fmu_blobs, run)


def _execute_run(fmu_blobs: Mapping[str, bytes], run: Dict[str, Any]) -> Dict[str, Any]:
    started = time.perf_counter()
    row: Dict[str, Any] = {"key": run["key"], "index": run["index"]}
    try:
        scenario = parse_scenario(run["scenario"], f"run {run['index']}", Path(run["base_dir"]))
        result = _worker_master(fmu_blobs, scenario.controller_fmu).run(scenario)
        row.update(_flat_metrics(compute_metrics(result.data, scenario.settle_time)))
        row["status"], row["error"] = SWEEP_STATUS[result.status], result.error or ""
        row["sim_wall_time_s"] = result.wall_time
    except Exception as exc:  # a failed run is data, never a failed sweep
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _flat_metrics(metrics: Dict[str, Any]) -> Dict[str, Any]:
    return {f"{axis}_{k}": v for axis in ("pitch", "yaw") for k, v in metrics[axis].items()}


# -- the table ----------------------------------------------------------------
def read_table(path: Path) -> List[Dict[str, str]]:
    """The rows of a run table (none when the file does not exist)."""
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def write_table(path: Path, rows: List[Dict[str, Any]], value_columns: Sequence[str]) -> None:
    """Rewrite the run table atomically, rows in run order."""
    columns = ["index", "key", "status", "error", "wall_time_s", "sim_wall_time_s", *value_columns,
               *METRIC_COLUMNS]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: int(r["index"])):
        writer.writerow({c: ("" if row.get(c) is None else row.get(c, "")) for c in columns})
    write_text(path, buf.getvalue())


# -- the cluster ----------------------------------------------------------------
def _local_cluster(n_workers: int, log_level: int):
    """A LocalCluster whose worker processes ignore SIGINT: a Ctrl-C on the
    terminal reaches the whole process group, and inside a worker it would
    land in FMU code (fmi2Fatal) and turn a good run into a failed row.  The
    sweep's own process handles the interrupt and cancels the runs in flight."""
    import signal
    import threading
    import dask
    from dask.distributed import LocalCluster
    from ..scratch import private_folder
    ignore = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if ignore else None
    try:
        # The scheduler's, nannies' and workers' scratch space inside this
        # process's folder (removed at exit), not a dask-scratch-space in $TMPDIR.
        with dask.config.set({"temporary-directory": str(private_folder("dask_"))}):
            return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                dashboard_address=None, silence_logs=log_level)
    finally:
        if ignore:
            signal.signal(signal.SIGINT, previous)


def _fmu_blobs(paths: Mapping[str, Path]) -> Dict[str, bytes]:
    return {name: Path(paths[name]).read_bytes() for name in (*CONTROLLER_FMUS, PLANT_FMU) if name in paths}


SCHEDULER_TIMEOUT = 10.0  # [s] to reach an existing scheduler


def _client(workers: Optional[int], scheduler: Optional[str]):
    """(client, cluster or None): a client of ``scheduler``, or of a new local cluster."""
    import logging
    from dask.distributed import Client
    from ..errors import InputError
    if scheduler:
        try:
            return Client(scheduler, timeout=SCHEDULER_TIMEOUT), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise InputError([f"--scheduler {scheduler}: cannot reach a dask scheduler there within "
                              f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}: {exc})"]) from None
    cluster = _local_cluster(workers or os.cpu_count() or 1, logging.CRITICAL)
    return Client(cluster), cluster


class _Dispatcher:
    """Keeps one run in flight per worker slot and collects results as rows."""

    def __init__(self, client, runs: List[Run], fmu_paths, run_function: Callable, value_columns,
                 rows: List[Dict[str, Any]], table: Path, bar: Progress, total: int):
        from dask.distributed import as_completed
        self.client, self.queue, self.run_function = client, list(runs), run_function
        self.value_columns, self.rows, self.table, self.bar, self.total = value_columns, rows, table, bar, total
        self.blobs = client.scatter(_fmu_blobs(fmu_paths), broadcast=True)
        self.by_future: Dict[str, Run] = {}
        self.completed = as_completed()

    def submit(self) -> None:
        run = self.queue.pop(0)
        payload = {"key": run.key, "index": run.index, "scenario": run.scenario, "base_dir": run.base_dir}
        fut = self.client.submit(self.run_function, self.blobs, payload, pure=False, key=f"run-{run.key}")
        self.by_future[fut.key] = run
        self.completed.add(fut)

    def run_all(self) -> None:
        """Gather results as they come, submit the next run, rewrite the table
        every couple of seconds."""
        slots = max(1, sum(self.client.nthreads().values()))
        for _ in range(min(slots, len(self.queue))):
            self.submit()
        from ..interrupts import pending
        last_write = time.perf_counter()
        failed = sum(1 for r in self.rows if r.get("status") != "ok")
        for fut in self.completed:
            if pending():  # a deferred signal (e.g. a sweep inside reproduce): stop as Ctrl-C does
                raise KeyboardInterrupt
            run = self.by_future.pop(fut.key)
            try:
                row = fut.result()
            except Exception as exc:  # KilledWorker and friends: the worker died
                row = {"key": run.key, "index": run.index, "status": "crashed",
                       "error": f"worker process died during the run ({type(exc).__name__})"}
            row.update({c: run.values.get(c) for c in self.value_columns})
            self.rows.append(row)
            failed += row["status"] != "ok"
            self.bar.update(len(self.rows), self.total, f"{failed} failed")
            if self.queue:
                self.submit()
            if time.perf_counter() - last_write > 2.0:
                write_table(self.table, self.rows, self.value_columns)
                last_write = time.perf_counter()

    def cancel(self) -> None:
        for fut in list(self.completed.futures):
            fut.cancel()


def run_sweep(spec: SweepSpec, runs: List[Run], fmu_paths: Mapping[str, Path], out_dir,
              workers: Optional[int] = None, scheduler: Optional[str] = None, progress: bool = True,
              run_function: Callable = execute_run) -> Dict[str, Any]:
    """Run every run not yet in ``out_dir/runs.csv``; write the table, the
    summary and the plots; return the summary dict.

    ``scheduler`` is the address of an existing dask scheduler; without it a
    ``LocalCluster`` of ``workers`` single-threaded process workers (default:
    the number of cores) is started and stopped.
    """
    import dask
    import distributed  # noqa: F401  (registers its configuration before dask.config.set below)
    from .report import summarize, write_summary

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = out / TABLE_NAME
    value_columns = spec.value_columns
    done_rows = {r["key"]: r for r in read_table(table)}
    todo = [r for r in runs if r.key not in done_rows]
    rows = list(done_rows.values())
    bar = Progress(progress, delay=0.0)
    bar.update(len(rows), len(runs), f"{sum(1 for r in rows if r.get('status') != 'ok')} failed")
    started = time.perf_counter()
    interrupted, execution_wall = False, 0.0
    config = {"distributed.scheduler.allowed-failures": 0,  # a run that kills its worker is not retried
              "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config):
        if todo:
            client, cluster = _client(workers, scheduler)
            try:
                dispatcher = _Dispatcher(client, todo, fmu_paths, run_function, value_columns, rows, table,
                                         bar, len(runs))
                exec_started = time.perf_counter()
                try:
                    dispatcher.run_all()
                except KeyboardInterrupt:
                    # Ctrl-C: keep every finished run, drop the ones in flight.
                    interrupted = True
                    dispatcher.cancel()
                execution_wall = time.perf_counter() - exec_started
            finally:
                write_table(table, rows, value_columns)
                client.close()
                if cluster is not None:
                    cluster.close()
    if not todo:
        write_table(table, rows, value_columns)
    bar.close()
    final_rows = read_table(table)
    summary = summarize(spec, final_rows, value_columns)
    summary["wall_time_s"] = time.perf_counter() - started
    summary["runs_this_session"] = len(todo)
    # From the first submission to the last result: cluster start-up excluded.
    summary["execution_wall_time_s"] = execution_wall
    summary["interrupted"] = interrupted
    write_summary(out, summary, final_rows)
    return summary
