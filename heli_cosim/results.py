"""Run folders: ``results.csv`` (fmpy.util CSV format), ``summary.json`` and
``tracking.png``.  Every file is written under a temporary name and renamed
into place, so a folder never holds a half-written file.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .errors import InputError
from .fileio import (FolderLock, StagedFiles, atomic_write, build_folders, claim_folder, mkstemp_beside,
                     output_folder_problems, temp_path, write_owner)
from .master import COLUMNS, RunResult
from .metrics import AXES, MetricsAccumulator
from .names import PLANT_FMU
from .scenario import Scenario
from .verdict import verdict

__all__ = ["run_to_folder", "RunRecord", "write_run", "load_run", "summary_s_max", "summary_problem",
           "is_legacy_run_folder", "MAX_SUMMARY_BYTES", "CsvSink", "column_units", "CSV_NAME",
           "SUMMARY_NAME", "PLOT_NAME"]

CSV_NAME, SUMMARY_NAME, PLOT_NAME = "results.csv", "summary.json", "tracking.png"

def column_units(controller_file, plant_file) -> Dict[str, str]:
    """The unit of every recorded column, as the FMUs declare it (their
    modelDescriptions are the one place units are written): the controller's
    inputs and outputs, the plant's disturbance inputs, and time [s]."""
    units = {"time": "s"}
    for name in COLUMNS[1:]:
        var = controller_file.variables.get(name) or plant_file.variables.get(name)
        units[name] = (var.unit if var is not None else None) or "1"
    return units


COUPLING_TEXT = {"gauss-seidel": "Gauss-Seidel, controller first, zero-order hold over each communication step",
                 "jacobi": "Jacobi (both FMUs fed the previous communication point's outputs), zero-order hold"}


def empty_rows() -> np.ndarray:
    return np.zeros(0, dtype=[(c, float) for c in COLUMNS])


def _csv_header(fh, names) -> None:
    fh.write(",".join(f'"{n}"' for n in names) + "\n")


def _csv_rows(fh, rows: np.ndarray) -> None:
    if len(rows):
        np.savetxt(fh, rows.view(np.float64).reshape(len(rows), -1), delimiter=",", fmt="%.17g")


def write_csv(path: Path, data: np.ndarray) -> None:
    """The fmpy.util CSV format: quoted header, one row per sample, %.17g."""
    with atomic_write(path) as fh:
        _csv_header(fh, data.dtype.names)
        _csv_rows(fh, data)


class CsvSink:
    """A master sink that streams rows to ``results.csv`` (under a temporary
    name until :meth:`close`) and accumulates the metrics as it goes, so a
    long run's memory stays flat.  It keeps a decimated copy (at most
    ``plot_rows`` rows) for the figure.
    """

    def __init__(self, path, expected_rows: int, settle_time: float, dt: float, plot_rows: int = 20000):
        self.path = Path(path)
        self.tmp: Optional[Path] = None
        self.metrics = MetricsAccumulator(settle_time, dt)
        self.keep_every = max(1, -(-expected_rows // plot_rows))
        self.rows_written = 0
        self._fh = None
        self._plot: list = []

    def write(self, rows: np.ndarray) -> None:
        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = mkstemp_beside(self.path)
            self.tmp = Path(tmp)
            self._fh = os.fdopen(fd, "w", newline="")
            _csv_header(self._fh, rows.dtype.names)
        _csv_rows(self._fh, rows)
        self.metrics.update(rows)
        first = (-self.rows_written) % self.keep_every
        self._plot.append(rows[first::self.keep_every].copy())
        self.rows_written += len(rows)

    def data(self) -> np.ndarray:
        """Nothing is kept for :attr:`RunResult.data`: the rows are on disk."""
        return empty_rows()

    def plot_data(self) -> np.ndarray:
        return np.concatenate(self._plot) if self._plot else empty_rows()

    def finish(self) -> Path:
        """Close the temporary file (a header-only one when no row came) and
        return its path; the run folder's writer puts it in place."""
        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.tmp = temp_path(self.path)
            self._fh = open(self.tmp, "w", newline="")
            _csv_header(self._fh, COLUMNS)
        self._fh.close()
        self._fh = None
        return self.tmp

    def discard(self) -> None:
        """Remove the temporary file of a run whose results are not kept."""
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError:  # the failed write that brought us here fails again on flush
                pass
            self._fh = None
        if self.tmp is not None and self.tmp.exists():
            self.tmp.unlink()


def _versions() -> Dict[str, str]:
    import fmpy
    import matplotlib
    out = {"python": platform.python_version(), "numpy": np.__version__, "fmpy": fmpy.__version__,
           "matplotlib": matplotlib.__version__}
    from importlib.metadata import PackageNotFoundError, version
    for name in ("pythonfmu", "pythonfmu3"):  # read, not imported: an FMU may import its own copy
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover
            pass
    return out


def summary_dict(result: RunResult, metrics: Dict[str, Any], fmus: Dict[str, Any], s_max: float,
                 units: Optional[Dict[str, str]] = None) -> Dict[str, Any]:
    sc = result.scenario
    simulated = result.steps_done * sc.step_size
    return {
        "scenario": sc.name,
        "description": sc.description,
        "source": str(sc.source) if sc.source else None,
        "complete": result.complete,
        "status": result.status.value,
        "error": result.error,
        "verdict": verdict(result, metrics, s_max).as_dict() if metrics else None,
        "simulation": {"start_time": sc.start_time, "stop_time": sc.stop_time,
                       "step_size": sc.step_size, "output_interval": sc.output_interval,
                       "settle_time": sc.settle_time, "steps_done": result.steps_done,
                       "simulated_time": simulated},
        "wall_time_s": result.wall_time,
        "real_time_factor": simulated / result.wall_time if result.wall_time > 0 else None,
        "coupling": COUPLING_TEXT[sc.coupling],
        "fmi_version": sc.fmi_version,  # the FMUs' own fmiVersion is in "fmus"
        "s_max": s_max,
        "metrics": metrics,
        "plant_overrides": sc.plant,
        "controller_overrides": sc.controller,
        "fmus": fmus,
        "columns": units,
        "versions": _versions(),
    }


def write_run(result: RunResult, out_dir, metrics: Dict[str, Any], fmus: Dict[str, Any], s_max: float,
              plot: bool = True, sink: Optional[CsvSink] = None,
              units: Optional[Dict[str, str]] = None) -> Dict[str, Path]:
    """Write the run folder; returns the paths written.  With a ``sink`` the
    CSV was streamed during the run and is only put in place here.

    The folder's files are one set: ``results.csv``, ``summary.json`` and
    (unless ``plot`` is False, or no row was recorded) ``tracking.png`` appear
    together, replacing the previous run's set (a previous figure that this
    run does not draw is removed); on an error nothing of the previous set is
    touched."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out / CSV_NAME, "summary": out / SUMMARY_NAME}
    with StagedFiles() as staged:
        if sink is not None:
            staged.adopt(paths["csv"], sink.finish())
            plot_data = sink.plot_data()
        else:
            write_csv(staged.stage(paths["csv"]), result.data)
            plot_data = result.data
        if plot and len(plot_data):
            from .plots import plot_run  # heavy
            paths["plot"] = out / PLOT_NAME
            status = "" if result.complete else " (incomplete)"
            plot_run(plot_data, staged.stage(paths["plot"]), f"{result.scenario.name}{status}", s_max=s_max)
        with open(staged.stage(paths["summary"]), "w") as fh:
            json.dump(_json_safe(summary_dict(result, metrics, fmus, s_max, units)), fh, indent=2)
        staged.commit(obsolete=[out / PLOT_NAME])
    return paths


def _json_safe(obj):
    """Strict JSON: non-finite floats become null."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


@dataclass
class RunRecord:
    """What :func:`run_to_folder` ran and wrote: the result, its metrics and
    verdict, the saturation bound S_max [V] of the run, and the files."""

    result: RunResult
    metrics: Dict[str, Any]
    verdict: Any  # heli_cosim.verdict.Verdict
    s_max: float
    written: Dict[str, Path]


def _fmu_info(file) -> Dict[str, Any]:
    md = file.model_description
    return {"path": str(file.path), "guid": md.guid, "fmiVersion": md.fmiVersion,
            "generationTool": md.generationTool, "generationDateAndTime": md.generationDateAndTime}


CSV_ROW_BYTES = 480  # [B] a results.csv row: 23 numbers in %.17g (about 430 B measured), rounded up
LARGE_OUTPUT = 2 ** 30  # [B] a results.csv beyond this gets a word before the run


def expected_csv_bytes(scenario) -> int:
    """About how large ``results.csv`` of a complete run of ``scenario`` gets [B]."""
    return (-(-scenario.n_steps // scenario.record_every) + 1) * CSV_ROW_BYTES


def run_to_folder(fmus, scenario, out_dir, *, plot: bool = True,
                  progress: Optional[Callable[[int, int], None]] = None,
                  notice: Callable[[str], None] = lambda text: None, force: bool = False) -> RunRecord:
    """Run ``scenario`` on the :class:`~heli_cosim.fmuset.FmuSet` ``fmus`` into
    the run folder ``out_dir``, with the guarantees of ``heli-cosim run``:

    * the scenario is checked against the FMUs (its FMI version, the
      parameters) before the folder is made;
    * the folder has one writer at a time (:class:`~heli_cosim.fileio.FolderLock`)
      and holds runs only (not a sweep's or tune's output);
    * rows stream to ``results.csv`` as they are recorded (memory stays flat);
    * ``results.csv``, ``summary.json`` (metrics, verdict, status, S_max,
      parameters, FMU identities, versions) and ``tracking.png`` appear as
      one set, replacing the previous run's; on a failure nothing of the
      previous set is touched and no temporary file is left.

    A run that stops early (divergence, an FMI error, a signal) is written
    too, marked incomplete; :attr:`RunRecord.result` says how it ended.

    A run whose ``results.csv`` will be larger than :data:`LARGE_OUTPUT` is
    announced through ``notice`` with its expected size; one that cannot fit
    the free space of the folder's file system is refused
    (:class:`~heli_cosim.errors.InputError`) before anything runs.

    The folder is taken by the rule of every output folder
    (:func:`heli_cosim.fileio.claim_folder`): missing, empty, or this
    scenario's run folder; never the build folder of ``fmus``; one holding
    other files only with ``force``.  A ``scenario`` that is not a
    :class:`~heli_cosim.scenario.Scenario` is a ``TypeError``.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"run_to_folder(): scenario must be a Scenario (heli_cosim.scenario.load_scenario reads a "
                        f"file), got {type(scenario).__name__} {scenario!r}"[:200])
    if not isinstance(out_dir, (str, os.PathLike)):
        raise TypeError(f"run_to_folder(): out_dir must be a path, got {type(out_dir).__name__}")
    out = Path(out_dir)
    problems = output_folder_problems(out, "out_dir", build_folders(getattr(fmus, "paths", {})))
    if out.exists() and not out.is_dir():
        problems.append(f"out_dir {out}: is not a folder")
    if problems:
        raise InputError(problems)
    master = fmus.master(scenario.controller_fmu)
    master.check(scenario)  # before the folder exists
    _check_size(scenario, out, notice)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        return _run_into(master, scenario, out, plot, progress, force)
    except BaseException:
        if created:  # a run that failed before writing anything leaves no folder of its own behind
            with contextlib.suppress(OSError):
                out.rmdir()
        raise


def is_legacy_run_folder(folder, name: str) -> bool:
    """True for a run folder of scenario ``name`` written before folders had
    owner files: our summary.json naming it, our results.csv header."""
    folder = Path(folder)
    try:
        if (folder / SUMMARY_NAME).stat().st_size > MAX_SUMMARY_BYTES:
            return False
        summary = json.loads((folder / SUMMARY_NAME).read_text(encoding="utf-8"))
        with open(folder / CSV_NAME, encoding="utf-8") as fh:
            header = fh.readline(1 << 16).strip()
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return (isinstance(summary, dict) and summary.get("scenario") == name
            and header == ",".join(f'"{n}"' for n in COLUMNS))


def _run_into(master, scenario, out: Path, plot: bool, progress, force: bool = False) -> RunRecord:
    cfile, pfile = master.controller_file, master.plant_file
    with FolderLock(out):  # one writer per run folder
        claim_folder(out, "run", scenario.name, write=False, force=force,  # claimed with the first set
                     adopt=lambda folder: is_legacy_run_folder(folder, scenario.name))
        sink = CsvSink(out / CSV_NAME, -(-scenario.n_steps // scenario.record_every), scenario.settle_time,
                       scenario.output_interval)
        try:
            result = master.run(scenario, progress, sink=sink, checked=True)
            s_max = master.s_max(scenario)
            metrics = sink.metrics.result()
            written = write_run(result, out, metrics, {scenario.controller_fmu: _fmu_info(cfile),
                                                       PLANT_FMU: _fmu_info(pfile)},
                                s_max, plot=plot, sink=sink, units=column_units(cfile, pfile))
            write_owner(out, "run", scenario.name)
        finally:
            sink.discard()  # nothing left when it was committed
    return RunRecord(result, metrics, verdict(result, metrics, s_max), s_max, written)


def _check_size(scenario, out: Path, notice: Callable[[str], None]) -> None:
    import shutil
    size = expected_csv_bytes(scenario)
    if size <= LARGE_OUTPUT:
        return
    existing = out
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    free = shutil.disk_usage(existing).free
    rows = -(-scenario.n_steps // scenario.record_every)
    what = (f"{scenario.location}: simulation.output_interval: {rows:,} rows of {scenario.output_interval:g} s make "
            f"a results.csv of about {size / 2 ** 30:.1f} GiB")
    if size > free:
        raise InputError([f"{what}, and {out} has {free / 2 ** 30:.1f} GiB free: record less often "
                          f"(a larger output_interval) or choose another --out"])
    notice(f"notice: {what} ({free / 2 ** 30:.1f} GiB free); a larger output_interval writes less")


MAX_SUMMARY_BYTES = 16 * 2 ** 20  # a summary.json is a few kB; beyond this it is not one
MAX_S_MAX = 1e6  # [V] a saturation bound beyond this is not a voltage (the figures draw it)
_METRIC_KEYS = ("rms_error", "max_abs_error", "iae", "rms_voltage", "saturated_fraction", "peak_abs_u",
                "windup_fraction", "chatter")  # what the metric table shows


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)


def summary_problem(summary: Any) -> Optional[str]:
    """Why ``summary`` (a parsed summary.json) is not one that plot and
    compare can use, or None: the metrics table with its settle time and both
    axes, numbers that are numbers, an S_max that is a voltage."""
    if not isinstance(summary, dict) or not isinstance(summary.get("metrics"), dict):
        return "not a heli-cosim run summary (no 'metrics' table)"
    metrics = summary["metrics"]
    if not _finite(metrics.get("settle_time")):
        return f"metrics.settle_time: missing or not a number (got {metrics.get('settle_time')!r})"[:200]
    for axis in AXES:
        table = metrics.get(axis)
        if not isinstance(table, dict):
            return f"metrics.{axis}: missing (a table of the {axis} metrics)"
        for key in _METRIC_KEYS:
            if key not in table:
                return f"metrics.{axis}.{key}: missing"
            if table[key] is not None and not _finite(table[key]):
                return f"metrics.{axis}.{key}: not a finite number (got {table[key]!r})"[:200]
    for key in ("simulation", "controller_overrides"):
        if summary.get(key) is not None and not isinstance(summary[key], dict):
            return f"{key}: not a table (got {type(summary[key]).__name__})"
    for key in ("start_time", "stop_time", "settle_time"):  # compare reads them
        value = (summary.get("simulation") or {}).get(key)
        if value is not None and not _finite(value):
            return f"simulation.{key}: not a number (got {value!r})"[:200]
    value = summary.get("s_max", (summary.get("controller_overrides") or {}).get("S_max"))
    if value is not None and not (_finite(value) and 0 < value <= MAX_S_MAX):
        return f"s_max: {value!r} is not a saturation bound (a number of volts > 0 and <= {MAX_S_MAX:g})"[:200]
    return None


def summary_s_max(summary: Dict[str, Any]) -> Optional[float]:
    """The saturation bound S_max [V] of a run folder's summary; None for a
    summary written before it was recorded there that does not override it."""
    value = summary.get("s_max", (summary.get("controller_overrides") or {}).get("S_max"))
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None


PLOT_ROWS = 20_000  # rows a figure needs at most; longer records are read every k-th row


def _count_rows(path: Path) -> int:
    """Data lines of a CSV file (after its header), counted in 1 MiB blocks."""
    lines, last = 0, b"\n"
    with open(path, "rb") as fh:
        while True:
            block = fh.read(2 ** 20)
            if not block:
                break
            lines += block.count(b"\n")
            last = block[-1:]
    return max(0, lines - 1 + (last != b"\n"))


def load_run(run_dir, max_rows: Optional[int] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
    """Read a run folder written by :func:`write_run`: (structured data, summary).

    With ``max_rows`` a longer record is read as every k-th row (the first
    row kept, k the smallest stride that fits), streamed, so that memory
    stays bounded by ``max_rows`` whatever the file's length: what a figure
    of a ten-hour run needs.  Without it every row is read."""
    run = Path(run_dir)
    problems = [f"{run / n}: missing (not a heli-cosim run folder?)"
                for n in (CSV_NAME, SUMMARY_NAME) if not (run / n).is_file()]
    if problems:
        raise InputError(problems)
    import itertools
    import warnings
    csv_path = run / CSV_NAME
    try:
        size = (run / SUMMARY_NAME).stat().st_size
    except OSError as exc:
        raise InputError([f"{run / SUMMARY_NAME}: cannot read ({exc.strerror or exc})"]) from None
    if size > MAX_SUMMARY_BYTES:
        raise InputError([f"{run / SUMMARY_NAME}: {size / 2 ** 20:.0f} MiB, larger than the "
                          f"{MAX_SUMMARY_BYTES // 2 ** 20} MiB of any run summary: not a heli-cosim run summary"])
    try:
        summary = json.loads((run / SUMMARY_NAME).read_text(encoding="utf-8"))
        stride = 1 if not max_rows else max(1, -(-_count_rows(csv_path) // max_rows))
        with open(csv_path, encoding="utf-8") as fh:
            names = [n.strip().strip('"') for n in fh.readline().strip().split(",")]
            with warnings.catch_warnings():  # a header-only table is our own message below, not numpy's
                warnings.simplefilter("ignore", UserWarning)
                plain = np.loadtxt(itertools.islice(fh, 0, None, stride), delimiter=",", ndmin=2)
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        raise InputError([f"{run}: unreadable run folder ({type(exc).__name__}: {exc})"[:300]]) from None
    problem = summary_problem(summary)
    if problem:
        raise InputError([f"{run / SUMMARY_NAME}: {problem}"])
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError([f"{csv_path}: line 1: column {', '.join(map(repr, repeated))} appears more than once"])
    missing = [n for n in COLUMNS if n not in names]
    if missing:
        raise InputError([f"{csv_path}: missing columns {', '.join(missing)}"])
    if plain.size and plain.shape[1] != len(names):
        raise InputError([f"{csv_path}: {plain.shape[1]} values per row for {len(names)} columns"])
    dtype = np.dtype([(n, np.float64) for n in names])
    data = np.ascontiguousarray(plain).view(dtype).reshape(-1) if plain.size else np.zeros(0, dtype)
    return data, summary
