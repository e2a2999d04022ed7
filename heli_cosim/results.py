"""Run folders: ``results.csv`` (fmpy.util CSV format), ``summary.json`` and
``tracking.png``.  Every file is written under a temporary name and renamed
into place, so a folder never holds a half-written file.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np

from .errors import InputError
from .fileio import TEMP_SUFFIX, StagedFiles, atomic_write, temp_path
from .master import COLUMNS, RunResult

__all__ = ["write_run", "load_run", "CsvSink", "UNITS", "CSV_NAME", "SUMMARY_NAME", "PLOT_NAME"]

CSV_NAME, SUMMARY_NAME, PLOT_NAME = "results.csv", "summary.json", "tracking.png"

UNITS = {"time": "s", "theta": "rad", "phi": "rad", "theta_dot": "rad/s", "phi_dot": "rad/s",
         "theta_ref": "rad", "phi_ref": "rad", "theta_ref_dot": "rad/s", "phi_ref_dot": "rad/s",
         "theta_ref_ddot": "rad/s2", "phi_ref_ddot": "rad/s2", "d_pitch": "rad/s2", "d_yaw": "rad/s2",
         "Vp": "V", "Vy": "V", "u_pitch": "V", "u_yaw": "V", "e_pitch": "rad", "e_yaw": "rad",
         "xi_hat_pitch": "rad/s2", "xi_hat_yaw": "rad/s2", "nn_pitch": "rad/s2", "nn_yaw": "rad/s2"}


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
        from .metrics import MetricsAccumulator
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
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=TEMP_SUFFIX, dir=self.path.parent)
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
    try:
        import pythonfmu
        out["pythonfmu"] = pythonfmu.__version__
    except Exception:  # pragma: no cover
        pass
    return out


def summary_dict(result: RunResult, metrics: Dict[str, Any], fmus: Dict[str, Any],
                 s_max: Optional[float] = None) -> Dict[str, Any]:
    from .verdict import verdict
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
        "metrics": metrics,
        "plant_overrides": sc.plant,
        "controller_overrides": sc.controller,
        "fmus": fmus,
        "columns": {name: UNITS[name] for name in COLUMNS},
        "versions": _versions(),
    }


def write_run(result: RunResult, out_dir, metrics: Dict[str, Any], fmus: Dict[str, Any],
              plot: bool = True, s_max: Optional[float] = None,
              sink: Optional[CsvSink] = None) -> Dict[str, Path]:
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
            from .plots import plot_run
            paths["plot"] = out / PLOT_NAME
            status = "" if result.complete else " (incomplete)"
            plot_run(plot_data, staged.stage(paths["plot"]), f"{result.scenario.name}{status}", s_max=s_max)
        with open(staged.stage(paths["summary"]), "w") as fh:
            json.dump(_json_safe(summary_dict(result, metrics, fmus, s_max)), fh, indent=2)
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


def load_run(run_dir) -> Tuple[np.ndarray, Dict[str, Any]]:
    """Read a run folder written by :func:`write_run`: (structured data, summary)."""
    run = Path(run_dir)
    problems = [f"{run / n}: missing (not a heli-cosim run folder?)"
                for n in (CSV_NAME, SUMMARY_NAME) if not (run / n).is_file()]
    if problems:
        raise InputError(problems)
    try:
        summary = json.loads((run / SUMMARY_NAME).read_text())
        with open(run / CSV_NAME) as fh:
            names = [n.strip().strip('"') for n in fh.readline().strip().split(",")]
            plain = np.loadtxt(fh, delimiter=",", ndmin=2)
    except (ValueError, OSError) as exc:
        raise InputError([f"{run}: unreadable run folder ({exc})"]) from None
    if not isinstance(summary, dict) or not isinstance(summary.get("metrics"), dict):
        raise InputError([f"{run / SUMMARY_NAME}: not a heli-cosim run summary (no 'metrics' table)"])
    missing = [n for n in COLUMNS if n not in names]
    if missing:
        raise InputError([f"{run / CSV_NAME}: missing columns {', '.join(missing)}"])
    dtype = np.dtype([(n, np.float64) for n in names])
    data = np.ascontiguousarray(plain).view(dtype).reshape(-1) if plain.size else np.zeros(0, dtype)
    return data, summary
