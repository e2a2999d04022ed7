"""Running a sweep's runs on dask.distributed, and its run table.

:func:`run_sweep` executes runs on a dask cluster (a local one of process
workers by default, or any scheduler by address; :mod:`heli_cosim.cluster`):

* the FMUs (of the sweep's one FMI version) are sent to each worker once; a
  worker extracts and instantiates them once and reuses the instances across
  runs (``fmi2Reset`` / ``fmi3Reset``);
* at most one run is in flight per worker thread, so a worker that dies
  takes only its own run with it; that run is recorded as ``crashed``;
* failures are data: every run ends as a row of the table with its
  :class:`~heli_cosim.master.RunStatus` and error message;
* the table is rewritten atomically as results arrive, and runs whose row is
  already in it are skipped, so an interrupted sweep resumes; rows of runs
  that were cut off from outside (``crashed``, ``interrupted``) are run again.

A table damaged by a crash or a power loss (a torn last row) loses that row,
which is run again; any other damage is bad input naming the file.
"""

from __future__ import annotations

import csv
import io
import math
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

from ..cluster import connect, fmu_blobs, worker_master
from ..errors import InputError
from ..fileio import FolderLock, OWNER_FILE, claim_folder, write_text
from ..interrupts import pending
from ..metrics import METRIC_UNITS, compute_metrics
from ..outcomes import RunStatus
from ..progress import Progress
from ..scenario import parse_scenario
from .report import summarize, write_summary
from .spec import Run, SweepSpec

__all__ = ["run_sweep", "execute_run", "is_legacy_sweep_folder", "read_table", "write_table", "table_columns",
           "TABLE_NAME", "METRIC_COLUMNS", "CLUSTER_CONFIG"]

TABLE_NAME = "runs.csv"
METRIC_COLUMNS = [f"{axis}_{k}" for axis in ("pitch", "yaw") for k in METRIC_UNITS]
_FIXED_COLUMNS = ["index", "key", "status", "error", "wall_time_s", "sim_wall_time_s"]
MAX_TABLE_BYTES = 256 * 2 ** 20  # a run table of 100 000 runs is about 60 MB
# The dask configuration of a sweep's cluster (also for a cluster started to serve several sweeps).
CLUSTER_CONFIG = {"distributed.scheduler.allowed-failures": 0,  # a run that kills its worker is not retried
                  "distributed.scheduler.worker-saturation": 1.0}


def table_columns(value_columns: Sequence[str]) -> List[str]:
    """The columns of a run table with these grid and sampled key paths."""
    return [*_FIXED_COLUMNS, *value_columns, *METRIC_COLUMNS]


# -- on the worker ------------------------------------------------------------
def execute_run(blobs: Mapping[str, bytes], run: Dict[str, Any]) -> Dict[str, Any]:
    """Run one sweep run on this worker; always returns a result row.  A
    diverging run's numeric overflow is its status, not a printed warning."""
    import warnings
    import numpy as np
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _execute_run(blobs, run)


def _execute_run(blobs: Mapping[str, bytes], run: Dict[str, Any]) -> Dict[str, Any]:
    started = time.perf_counter()
    row: Dict[str, Any] = {"key": run["key"], "index": run["index"]}
    try:
        scenario = parse_scenario(run["scenario"], run["where"], Path(run["base_dir"]))
        result = worker_master(blobs, scenario.controller_fmu, scenario.fmi_version).run(scenario)
        row.update(_flat_metrics(compute_metrics(result.data, scenario.settle_time)))
        row["status"], row["error"] = result.status.value, result.error or ""
        row["sim_wall_time_s"] = result.wall_time
    except Exception as exc:  # a failed run is data, never a failed sweep
        row.update(status=RunStatus.FAILED.value, error=f"{run['where']}: {type(exc).__name__}: {exc}")
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _flat_metrics(metrics: Dict[str, Any]) -> Dict[str, Any]:
    return {f"{axis}_{k}": v for axis in ("pitch", "yaw") for k, v in metrics[axis].items()}


# -- the table ----------------------------------------------------------------
def _row_problem(row: Dict[str, Optional[str]], columns: Sequence[str]) -> Optional[str]:
    """Why a table row is not one that this code wrote, or None."""
    if None in row or any(row.get(c) is None for c in columns):
        return "has a different number of fields than the header"
    try:
        if int(row["index"]) < 0:
            raise ValueError
    except ValueError:
        return f"index {row['index']!r} is not a run number"
    if len(row["key"]) != 16 or any(c not in "0123456789abcdef" for c in row["key"]):
        return "key is not a run's hash"
    try:
        status = RunStatus.read(row["status"])
    except ValueError:
        return f"status {row['status']!r} is not one of {', '.join(s.value for s in RunStatus)}"
    for c in columns[len(_FIXED_COLUMNS):]:
        text = row[c]
        if c in METRIC_COLUMNS:
            try:
                if text and not math.isfinite(float(text)) and status is RunStatus.OK:
                    return f"{c} is not a finite number"
            except ValueError:
                return f"{c} {text!r} is not a number"
    if status is RunStatus.OK and not all(row[c] for c in METRIC_COLUMNS if c.endswith("_rms_error")):
        return "an ok run without its metrics"
    return None


def read_table(path: Path, value_columns: Optional[Sequence[str]] = None,
               notice: Callable[[str], None] = lambda text: None) -> List[Dict[str, str]]:
    """The rows of a run table (none when the file does not exist).

    A torn last row (a last line without its newline: what a crash or a power
    loss while the table was written leaves) is dropped with a ``notice``, so
    that its run is done again.  A file that is not a run table of this sweep
    (``value_columns``), or whose damage is not at its end, is an
    :class:`~heli_cosim.errors.InputError` naming the file and the line."""
    if not path.is_file():
        return []
    where = str(path)
    if path.stat().st_size > MAX_TABLE_BYTES:
        raise InputError([f"{where}: larger than {MAX_TABLE_BYTES // 2 ** 20} MiB: not a run table"])
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError([f"{where}: not a run table (not UTF-8 text at byte {exc.start}); move it away to "
                          "start afresh"]) from None
    except OSError as exc:
        raise InputError([f"{where}: cannot read ({exc.strerror or exc})"]) from None
    if "\n" not in text:  # cut off before the header was complete: nothing was recorded yet
        if text:
            notice(f"notice: {where}: cut off before its first row; the sweep starts afresh")
        return []
    torn = not text.endswith("\n")  # every row this code writes ends with a newline
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        header = reader.fieldnames or []
        expected = table_columns(value_columns) if value_columns is not None else None
        if expected is not None and list(header) != expected or \
                not all(c in header for c in (*_FIXED_COLUMNS, *METRIC_COLUMNS)):
            raise InputError([f"{where}: line 1: not the header of this sweep's run table (expected the columns "
                              f"{', '.join(expected or table_columns([]))}); move the file away to start afresh"])
        rows = list(reader)
    except csv.Error as exc:
        raise InputError([f"{where}: line {reader.line_num}: not CSV ({exc}); move the file away to start "
                          "afresh"]) from None
    if torn and rows:
        rows.pop()
        notice(f"notice: {where}: its last row was cut off (line {len(rows) + 2}); that run is done again")
    for k, row in enumerate(rows):
        problem = _row_problem(row, header)
        if problem is not None:
            raise InputError([f"{where}: line {k + 2}: {problem}; move the file away to start afresh"])
    return rows


def write_table(path: Path, rows: List[Dict[str, Any]], value_columns: Sequence[str]) -> None:
    """Rewrite the run table atomically, rows in run order."""
    columns = table_columns(value_columns)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: int(r["index"])):
        writer.writerow({c: ("" if row.get(c) is None else row.get(c, "")) for c in columns})
    write_text(path, buf.getvalue())


class _Dispatcher:
    """Keeps one run in flight per worker slot and collects results as rows."""

    def __init__(self, client, runs: List[Run], fmu_paths, run_function: Callable, value_columns,
                 rows: List[Dict[str, Any]], table: Path, bar: Progress, total: int):
        from dask.distributed import as_completed
        self.client, self.queue, self.run_function = client, list(runs), run_function
        self.value_columns, self.rows, self.table, self.bar, self.total = value_columns, rows, table, bar, total
        self.blobs = client.scatter(fmu_blobs(fmu_paths), broadcast=True)
        self.by_future: Dict[str, Run] = {}
        self.completed = as_completed()

    def submit(self) -> None:
        run = self.queue.pop(0)
        payload = {"key": run.key, "index": run.index, "scenario": run.scenario, "base_dir": run.base_dir,
                   "where": run.where}
        fut = self.client.submit(self.run_function, self.blobs, payload, pure=False, key=f"run-{run.key}")
        self.by_future[fut.key] = run
        self.completed.add(fut)

    def run_all(self) -> None:
        """Gather results as they come, submit the next run, rewrite the table
        every couple of seconds."""
        slots = max(1, sum(self.client.nthreads().values()))
        for _ in range(min(slots, len(self.queue))):
            self.submit()
        last_write = time.perf_counter()
        failed = sum(1 for r in self.rows if r.get("status") != RunStatus.OK.value)
        for fut in self.completed:
            if pending():  # a deferred signal (e.g. a sweep inside reproduce): stop as Ctrl-C does
                raise KeyboardInterrupt
            run = self.by_future.pop(fut.key)
            try:
                row = fut.result()
            except Exception as exc:  # KilledWorker and friends: the worker died
                row = {"key": run.key, "index": run.index, "status": RunStatus.CRASHED.value,
                       "error": f"{run.where}: the worker process died during the run ({type(exc).__name__})"}
            row.update({c: run.values.get(c) for c in self.value_columns})
            self.rows.append(row)
            failed += row["status"] != RunStatus.OK.value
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
              run_function: Callable = execute_run,
              notice: Callable[[str], None] = lambda text: None, force: bool = False) -> Dict[str, Any]:
    """Run every run not yet in ``out_dir/runs.csv``; write the table, the
    summary and the plots; return the summary dict.

    ``scheduler`` is the address of an existing dask scheduler; without it a
    ``LocalCluster`` of ``workers`` single-threaded process workers (default:
    the number of cores) is started and stopped.

    The folder belongs to this sweep (:func:`heli_cosim.fileio.claim_folder`):
    another process writing it, or another sweep's results in it, is an
    :class:`~heli_cosim.errors.InputError` and nothing is touched.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):
        _claim(spec, out, force)
        return _run_sweep(spec, runs, fmu_paths, out, workers, scheduler, progress, run_function, notice)


def is_legacy_sweep_folder(folder) -> bool:
    """A folder from before folders had owners that holds a run table (whose
    columns :func:`run_sweep` then checks)."""
    return (Path(folder) / TABLE_NAME).is_file()


def _claim(spec: SweepSpec, out: Path, force: bool = False) -> None:
    """The folder is this sweep's: claimed, or a resume of it.  A table from
    before folders had owners is adopted when its columns are this sweep's."""
    table = out / TABLE_NAME
    if not (out / OWNER_FILE).exists() and table.is_file():
        with open(table, newline="", encoding="utf-8", errors="replace") as fh:
            header = next(csv.reader([fh.readline()]), [])
        if header != table_columns(spec.value_columns):
            raise InputError([f"{out}: holds another sweep's run table ({table.name} has other columns than "
                              f"{spec.name!r} writes); choose another --out"])
    claim_folder(out, "sweep", spec.name, spec.fingerprint, parts=spec.parts, force=force,
                 adopt=is_legacy_sweep_folder)


def _run_sweep(spec, runs, fmu_paths, out: Path, workers, scheduler, progress, run_function, notice):
    table = out / TABLE_NAME
    value_columns = spec.value_columns
    wanted = {r.key for r in runs}
    done_rows = {r["key"]: r for r in read_table(table, value_columns, notice)
                 if not RunStatus.read(r["status"]).redo and r["key"] in wanted}
    todo = [r for r in runs if r.key not in done_rows]
    rows = list(done_rows.values())
    bar = Progress(progress, delay=0.0)
    bar.update(len(rows), len(runs), f"{sum(1 for r in rows if r.get('status') != 'ok')} failed")
    started = time.perf_counter()
    interrupted, execution_wall = False, 0.0
    if todo:
        with connect(workers, scheduler, CLUSTER_CONFIG) as client:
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
    else:
        write_table(table, rows, value_columns)
    bar.close()
    final_rows = read_table(table, value_columns)
    summary = summarize(spec, final_rows, value_columns)
    summary["wall_time_s"] = time.perf_counter() - started
    summary["runs_this_session"] = len(todo)
    # From the first submission to the last result: cluster start-up excluded.
    summary["execution_wall_time_s"] = execution_wall
    summary["interrupted"] = interrupted
    summary["fmi_version"] = spec.fmi_version
    write_summary(out, summary, final_rows)
    return summary
