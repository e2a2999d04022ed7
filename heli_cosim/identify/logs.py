"""Reading rig logs for identification: CSV (``time,u_pitch,u_yaw,pitch,yaw``
in s, V, rad, other names and units mapped by options), MATLAB ``.mat``
files as QUARC and Simulink write them, and heli-cosim's own run folders
(``results.csv``: ``time``, ``Vp``, ``Vy``, ``theta``, ``phi``).

Every problem of every log is collected and raised as one
:class:`~heli_cosim.errors.InputError`, each naming its file (and row or
column): a log that cannot be identified from is refused here, before any fit.
Nothing here fits or writes.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..errors import InputError
from .model import Rig

__all__ = ["Log", "LogFormat", "read_logs", "CANONICAL", "ANGLE_UNITS", "MIN_DURATION"]

CANONICAL = ("time", "u_pitch", "u_yaw", "pitch", "yaw")  # s, V, V, rad, rad
RUN_COLUMNS = {"time": "time", "u_pitch": "Vp", "u_yaw": "Vy", "pitch": "theta", "yaw": "phi"}
ANGLE_UNITS = ("rad", "deg", "counts")
TIME_UNITS = {"s": 1.0, "ms": 1e-3}
MIN_DURATION = 10.0  # [s] shortest log: five 2-s segments, four for the fit and one held back
MAX_RATE = 20.0  # [rad/s] no 2-DOF helicopter turns this fast: a faster angle is in other units
STOP_SHARE = 0.5  # a log whose pitch rests on a stop for more than this share says little about pitch


@dataclass
class Log:
    """One log in SI units.

    Attributes
    ----------
    name : str
        The file, for messages and the report.
    time : ndarray, shape (N,)
        Sample times [s], strictly increasing.
    u : ndarray, shape (N, 2)
        Applied pitch and yaw voltages [V], each held until the next sample.
    y : ndarray, shape (N, 2)
        Measured pitch and yaw [rad].
    d : ndarray, shape (N, 2), or None
        A known disturbance on the accelerations [rad/s^2] (a simulated log's ``d_pitch``, ``d_yaw``).
    """

    name: str
    time: np.ndarray
    u: np.ndarray
    y: np.ndarray
    d: Optional[np.ndarray] = None


@dataclass
class LogFormat:
    """How to read the logs: column names and units.

    Attributes
    ----------
    columns : dict
        Canonical name (:data:`CANONICAL`) to the log's column or variable name.
    pitch_unit, yaw_unit : str
        ``rad``, ``deg`` or ``counts`` (encoder counts; the rig's counts per turn convert them).
    time_unit : str
        ``s`` or ``ms``.
    voltage_scale : float
        Factor from the logged voltage to volts (e.g. 1e-3 for mV, or an amplifier gain).
    """

    columns: Dict[str, str] = field(default_factory=lambda: {c: c for c in CANONICAL})
    pitch_unit: str = "rad"
    yaw_unit: str = "rad"
    time_unit: str = "s"
    voltage_scale: float = 1.0


def _angle_factor(unit: str, counts: int, axis: str, where: str, problems: List[str]) -> float:
    if unit == "rad":
        return 1.0
    if unit == "deg":
        return math.pi / 180.0
    if counts <= 0:
        problems.append(f"{where}: {axis} in encoder counts needs the counts per turn (--encoder-counts)")
        return float("nan")
    return 2.0 * math.pi / counts


def _read_csv(path: Path, fmt: LogFormat, problems: List[str]) -> Optional[Dict[str, np.ndarray]]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        problems.append(f"{path}: unreadable ({type(exc).__name__}: {exc})")
        return None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        problems.append(f"{path}: empty file")
        return None
    header = [h.strip().strip('"') for h in rows[0]]
    if "Vp" in header and "theta" in header and fmt.columns == {c: c for c in CANONICAL}:
        columns = RUN_COLUMNS  # heli-cosim's own results.csv
    else:
        columns = fmt.columns
    missing = [f"{canon} ({name})" if name != canon else name for canon, name in columns.items()
               if name not in header]
    if missing:
        problems.append(f"{path}: missing columns {', '.join(missing)} (header: {', '.join(header[:12])}); "
                        f"map yours with --columns time=...,u_pitch=...,u_yaw=...,pitch=...,yaw=...")
        return None
    wanted = {canon: header.index(name) for canon, name in columns.items()}
    if "d_pitch" in header and "d_yaw" in header and columns is RUN_COLUMNS:
        wanted["d_pitch"], wanted["d_yaw"] = header.index("d_pitch"), header.index("d_yaw")
    out = {k: np.empty(len(rows) - 1) for k in wanted}
    bad = 0
    for i, row in enumerate(rows[1:]):
        for k, j in wanted.items():
            text = row[j].strip() if j < len(row) else ""
            try:
                out[k][i] = float(text) if text else math.nan
            except ValueError:
                out[k][i] = math.nan
                if bad == 0:
                    problems.append(f"{path}: row {i + 2}: {columns.get(k, k)} = {text!r} is not a number")
                bad += 1
    return out


def _mat_arrays(path: Path, fmt: LogFormat, problems: List[str]) -> Optional[Dict[str, np.ndarray]]:
    """A .mat file: one variable per canonical (mapped) name, or one matrix of five rows or columns
    [time, u_pitch, u_yaw, pitch, yaw] (QUARC's and Simulink's To File block writes rows), or a
    Simulink structure with time (``x.time``, ``x.signals.values`` with four columns)."""
    try:
        import scipy.io
        mat = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except Exception as exc:  # scipy raises several types for a file that is not a .mat file
        problems.append(f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc})"[:300])
        return None
    names = {k: v for k, v in mat.items() if not k.startswith("__")}
    if all(name in names for name in fmt.columns.values()):
        return {canon: np.asarray(names[name], dtype=float).reshape(-1) for canon, name in fmt.columns.items()}
    for value in names.values():
        if hasattr(value, "time") and hasattr(value, "signals"):
            values = np.atleast_2d(np.asarray(value.signals.values, dtype=float))
            if values.shape[0] != np.size(value.time):
                values = values.T
            if values.ndim == 2 and values.shape[1] == 4:
                return {"time": np.asarray(value.time, dtype=float).reshape(-1),
                        **{c: values[:, j] for j, c in enumerate(CANONICAL[1:])}}
    matrices = [np.asarray(v, dtype=float) for v in names.values()
                if isinstance(v, np.ndarray) and v.ndim == 2 and 5 in v.shape and v.dtype.kind in "fiu"]
    if len(matrices) == 1:
        m = matrices[0] if matrices[0].shape[0] == 5 else matrices[0].T
        return {c: m[j] for j, c in enumerate(CANONICAL)}
    problems.append(f"{path}: no variables {', '.join(fmt.columns.values())}, and not one 5-row matrix "
                    f"[time; u_pitch; u_yaw; pitch; yaw] (variables: {', '.join(sorted(names)) or 'none'})")
    return None


def _check_present(name: str, a: Dict[str, np.ndarray], problems: List[str]) -> bool:
    """Append the problems of a log with too few rows or missing samples; True when it has neither.

    Parameters
    ----------
    name : str
        The log's file, for the messages.
    a : dict
        The log's columns (``CANONICAL``) in SI units [s, V, V, rad, rad].
    problems : list of str
        Where the problems go.
    """
    n = len(a["time"])
    if n < 3:
        problems.append(f"{name}: too short: {n} samples (at least {MIN_DURATION:g} s are needed)")
        return False
    clean = True
    for k in CANONICAL:
        finite = np.isfinite(a[k])
        if not finite.all():
            first = int(np.argmin(finite))
            problems.append(f"{name}: {k}: {int((~finite).sum())} missing or non-numeric samples, the first at "
                            f"row {first + 2} (missing samples are not filled in: cut them out or log again)")
            clean = False
    return clean


def _check_time(name: str, t: np.ndarray, steps: np.ndarray, problems: List[str]) -> bool:
    """Append the problems of the time column [s]; False when time runs backwards (nothing more to check).

    ``steps`` is ``np.diff(t)`` [s]; a log too short in seconds or with a gap can still be checked further,
    so that every problem is reported at once.
    """
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0))
        problems.append(f"{name}: time goes backwards or repeats at row {i + 3} (t = {t[i + 1]:g} s after "
                        f"{t[i]:g} s): one log per file, in time order")
        return False
    if t[-1] - t[0] < MIN_DURATION:
        problems.append(f"{name}: too short: {t[-1] - t[0]:.3g} s (at least {MIN_DURATION:g} s; 60 s or more "
                        f"gives tight intervals)")
    median = float(np.median(steps))
    if steps.max() > 10 * median and steps.max() > 0.05:
        i = int(np.argmax(steps))
        problems.append(f"{name}: a gap of {steps[i]:.3g} s after t = {t[i]:g} s (median step {median:.3g} s): "
                        f"missing samples; cut the log there into two files")
    return True


def _check_voltages(name: str, a: Dict[str, np.ndarray], rig: Rig, problems: List[str]) -> None:
    """Append the problems of the voltage columns [V]: constant (no excitation) or in another unit."""
    for k in ("u_pitch", "u_yaw"):
        if np.ptp(a[k]) < 1e-3:
            problems.append(f"{name}: {k} is constant ({a[k][0]:g} V): the log does not excite the motors; log a "
                            f"closed-loop experiment with dither (heli-cosim excite)")
        elif np.abs(a[k]).max() > 2 * rig.v_max:
            problems.append(f"{name}: {k} reaches {np.abs(a[k]).max():.4g} V, twice V_max = {rig.v_max:g} V: "
                            f"another unit (mV?) or amplifier gain; scale it with --voltage-scale or set --v-max")


def _check_angles(name: str, a: Dict[str, np.ndarray], steps: np.ndarray, rig: Rig, problems: List[str]) -> None:
    """Append the problems of the angle columns [rad]: not moving, or too fast for radians.

    ``steps`` are the time steps [s]; "does not move" means a range within one encoder count.
    """
    counts = {"pitch": rig.counts_pitch, "yaw": rig.counts_yaw}
    for k in ("pitch", "yaw"):
        step = 2 * math.pi / counts[k] if counts[k] else 1e-6
        if np.ptp(a[k]) <= step:
            problems.append(f"{name}: {k} does not move (range {np.ptp(a[k]):.3g} rad): nothing to identify")
            continue
        rate = np.abs(np.diff(a[k])) / steps
        fast = np.percentile(rate, 99)
        if fast > MAX_RATE:
            problems.append(f"{name}: {k} moves at {fast:.3g} units/s, faster than any rig turns in rad/s: "
                            f"degrees or counts? (--{k}-unit deg / counts)")


def _check_stops(name: str, pitch: np.ndarray, rig: Rig, problems: List[str]) -> None:
    """Append the problems of the pitch [rad] against the rig's stops: beyond them (other units or other
    stops), or resting on one most of the time (the log then says little about pitch)."""
    span = rig.pitch_max - rig.pitch_min
    lo, hi = pitch.min(), pitch.max()
    if lo < rig.pitch_min - 0.1 * span or hi > rig.pitch_max + 0.1 * span:
        problems.append(f"{name}: pitch spans [{lo:.4g}, {hi:.4g}] rad, beyond the stops "
                        f"[{rig.pitch_min:g}, {rig.pitch_max:g}] rad: other units (--pitch-unit) or other "
                        f"stops (--pitch-stops)")
        return
    near = max(2 * math.pi / rig.counts_pitch if rig.counts_pitch else 0.0, 0.005)
    at_stop = (pitch <= rig.pitch_min + near) | (pitch >= rig.pitch_max - near)
    if at_stop.mean() > STOP_SHARE:
        problems.append(f"{name}: pitch rests on a stop in {100 * at_stop.mean():.0f} % of the samples: "
                        f"the log says little about pitch; keep the pitch between the stops "
                        f"(smaller references, heli-cosim excite)")


def _check(name: str, a: Dict[str, np.ndarray], rig: Rig, problems: List[str]) -> bool:
    """Problems of a log already in SI units; True when it can be used.

    Parameters
    ----------
    name : str
        The log's file, for the messages.
    a : dict
        The log's columns (``CANONICAL``) in SI units [s, V, V, rad, rad].
    rig : Rig
        V_max [V], encoder counts and stops [rad] the log is checked against.
    problems : list of str
        Where the problems go, each naming the file.
    """
    before = len(problems)
    if not _check_present(name, a, problems):
        return False
    t = a["time"]
    steps = np.diff(t)
    if not _check_time(name, t, steps, problems):
        return False
    _check_voltages(name, a, rig, problems)
    _check_angles(name, a, steps, rig, problems)
    # a pitch in other units would be "beyond the stops" too: one message for one cause
    if rig.has_stops and not any("pitch moves at" in p for p in problems[before:]):
        _check_stops(name, a["pitch"], rig, problems)
    return len(problems) == before


def read_logs(paths: Sequence, fmt: LogFormat, rig: Rig) -> List[Log]:
    """Read and check every log.

    Parameters
    ----------
    paths : sequence of path-like
        CSV files, ``.mat`` files, run folders or their ``results.csv``.
    fmt : LogFormat
        Column names and units.
    rig : Rig
        V_max, stops and encoder counts (for counts as units and the checks).

    Returns
    -------
    list of Log

    Raises
    ------
    InputError
        Every problem of every log, one message each.
    """
    problems: List[str] = []
    logs: List[Log] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            path = path / "results.csv"
        if not path.is_file():
            problems.append(f"{path}: no such log")
            continue
        arrays = _mat_arrays(path, fmt, problems) if path.suffix.lower() == ".mat" else _read_csv(path, fmt,
                                                                                                    problems)
        if arrays is None:
            continue
        lengths = {len(v) for v in arrays.values()}
        if len(lengths) > 1:
            problems.append(f"{path}: the columns have different lengths {sorted(lengths)}")
            continue
        local: List[str] = []
        factors = {"pitch": _angle_factor(fmt.pitch_unit, rig.counts_pitch, "pitch", str(path), local),
                   "yaw": _angle_factor(fmt.yaw_unit, rig.counts_yaw, "yaw", str(path), local)}
        problems += local
        if local:
            continue
        si = {"time": arrays["time"] * TIME_UNITS[fmt.time_unit],
              "u_pitch": arrays["u_pitch"] * fmt.voltage_scale, "u_yaw": arrays["u_yaw"] * fmt.voltage_scale,
              "pitch": arrays["pitch"] * factors["pitch"], "yaw": arrays["yaw"] * factors["yaw"]}
        if not _check(str(path), si, rig, problems):
            continue
        d = None
        if "d_pitch" in arrays and (np.abs(arrays["d_pitch"]).max() > 0 or np.abs(arrays["d_yaw"]).max() > 0):
            d = np.stack([arrays["d_pitch"], arrays["d_yaw"]], axis=1)
        logs.append(Log(str(path), si["time"], np.stack([si["u_pitch"], si["u_yaw"]], axis=1),
                        np.stack([si["pitch"], si["yaw"]], axis=1), d))
    if not paths:
        problems.append("no log given")
    if problems:
        raise InputError(problems)
    return logs
