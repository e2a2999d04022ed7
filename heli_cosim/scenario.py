"""Scenario files (TOML): parsing and validation.

The format is documented key by key in ``scenarios/README.md``.  Validation
collects every problem, each as ``FILE: key.path: message``, and raises one
:class:`ScenarioError` holding them all; nothing is evaluated as code.
Parameter overrides are checked against the FMUs' model descriptions by
:func:`check_overrides` (names, types, min/max), before any FMU is
instantiated.
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional

from .errors import ScenarioError
from .signals import Constant, FilteredStep, Signal, Sine, SmoothStep, Table, Zero

__all__ = ["Scenario", "load_scenario", "parse_scenario", "check_overrides"]

REFERENCE_AXES = ("theta", "phi")
DISTURBANCE_AXES = ("pitch", "yaw")
_TOP_KEYS = {"name", "description", "controller_fmu", "simulation", "reference", "disturbance", "plant",
             "controller"}
CONTROLLER_FMUS = ("HeliController", "HeliLQRI")
_SIM_KEYS = {"start_time", "stop_time", "step_size", "output_interval", "settle_time", "angle_limit",
             "coupling"}
COUPLINGS = ("gauss-seidel", "jacobi")
_SIGNAL_KEYS = {
    "constant": ({"value"}, set()),
    "sine": (set(), {"amplitude", "omega", "phase", "offset", "terms"}),
    "step": ({"final", "time", "rise_time"}, {"initial"}),
    "filtered_step": ({"final", "time", "omega_n"}, {"initial"}),
    "table": ({"file"}, set()),
    "none": (set(), set()),
}
_MAX_STEPS = 10 ** 9
DEFAULT_ANGLE_LIMIT = 100.0  # [rad] divergence guard (about 16 turns), not a physical stop


@dataclass
class Scenario:
    """A validated scenario.  Times in seconds."""

    name: str
    source: Optional[Path]
    start_time: float
    stop_time: float
    step_size: float
    output_interval: float
    settle_time: float
    references: Dict[str, Signal]
    disturbances: Dict[str, Signal]
    plant: Dict[str, Any] = field(default_factory=dict)
    controller: Dict[str, Any] = field(default_factory=dict)
    description: str = ""
    angle_limit: Optional[float] = DEFAULT_ANGLE_LIMIT  # [rad]; |theta| or |phi| beyond it stops the run
    controller_fmu: str = "HeliController"  # which controller FMU: HeliController or HeliLQRI
    coupling: str = "gauss-seidel"  # or "jacobi" (see heli_cosim.master)
    data: Dict[str, Any] = field(default_factory=dict)  # the file's content, for the summary

    @property
    def n_steps(self) -> int:
        """Number of communication steps from start to stop."""
        return int(round((self.stop_time - self.start_time) / self.step_size))

    @property
    def record_every(self) -> int:
        """Communication steps between two recorded samples."""
        return int(round(self.output_interval / self.step_size))


class _Problems:
    def __init__(self, where: str):
        self.where = where
        self.items: List[str] = []

    def add(self, path: str, message: str) -> None:
        self.items.append(f"{self.where}: {path}: {message}")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(p: _Problems, table: dict, key: str, path: str, *, required: bool = False,
            default: Optional[float] = None, positive: bool = False,
            nonnegative: bool = False) -> Optional[float]:
    if key not in table:
        if required:
            p.add(f"{path}.{key}", "missing (required)")
        return default
    v = table[key]
    if not _is_number(v):
        p.add(f"{path}.{key}", f"must be a number, got {v!r}")
        return None
    v = float(v)
    if not math.isfinite(v):
        p.add(f"{path}.{key}", f"must be finite, got {v!r}")
        return None
    if abs(v) > 1e12:
        p.add(f"{path}.{key}", f"magnitude {v!r} is absurd (> 1e12)")
        return None
    if positive and not v > 0:
        p.add(f"{path}.{key}", f"must be > 0, got {v!r}")
        return None
    if nonnegative and v < 0:
        p.add(f"{path}.{key}", f"must be >= 0, got {v!r}")
        return None
    return v


def _unknown_keys(p: _Problems, table: dict, allowed: set, path: str) -> None:
    for key in table:
        if key not in allowed:
            shown = f"{path}.{key}" if path else key
            p.add(shown, f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _read_table(p: _Problems, path: str, file: Path) -> Optional[Table]:
    if not file.is_file():
        p.add(path, f"table file {str(file)!r} not found")
        return None
    try:
        with open(file, newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        p.add(path, f"cannot read {str(file)!r}: {exc}")
        return None
    if not rows:
        p.add(path, f"{str(file)!r} is empty")
        return None
    header = [h.strip() for h in rows[0]]
    allowed = ["time", "value", "value_dot", "value_ddot"]
    if header[:2] != ["time", "value"] or any(h not in allowed for h in header) or len(set(header)) != len(header):
        p.add(path, f"{str(file)!r}: header must be 'time,value' optionally followed by "
                    f"'value_dot', 'value_ddot'; got {','.join(header)!r}")
        return None
    columns: Dict[str, List[float]] = {h: [] for h in header}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            p.add(path, f"{str(file)!r} line {lineno}: {len(row)} fields, expected {len(header)}")
            return None
        for h, text in zip(header, row):
            try:
                value = float(text)
            except ValueError:
                p.add(path, f"{str(file)!r} line {lineno}: {h} {text!r} is not a number")
                return None
            if not math.isfinite(value):
                p.add(path, f"{str(file)!r} line {lineno}: {h} is not finite")
                return None
            columns[h].append(value)
    times = columns["time"]
    if len(times) < 2:
        p.add(path, f"{str(file)!r} needs at least two rows")
        return None
    if any(b <= a for a, b in zip(times, times[1:])):
        p.add(path, f"{str(file)!r}: time must be strictly increasing")
        return None
    return Table.from_columns(times, columns["value"], columns.get("value_dot"),
                              columns.get("value_ddot"))


def _signal(p: _Problems, spec: Any, path: str, base_dir: Path, allow_none: bool) -> Optional[Signal]:
    if not isinstance(spec, dict):
        p.add(path, f"must be a table with a 'kind' key, got {spec!r}")
        return None
    kinds = [k for k in _SIGNAL_KEYS if allow_none or k != "none"]
    kind = spec.get("kind")
    if kind not in kinds:
        p.add(f"{path}.kind", f"must be one of {', '.join(kinds)}; got {kind!r}"
              if "kind" in spec else f"missing (required; one of {', '.join(kinds)})")
        return None
    required, optional = _SIGNAL_KEYS[kind]
    _unknown_keys(p, spec, required | optional | {"kind"}, path)
    n_before = len(p.items)
    if kind == "none":
        return Zero()
    if kind == "constant":
        v = _number(p, spec, "value", path, required=True)
        return None if len(p.items) > n_before else Constant(v)
    if kind in ("step", "filtered_step"):
        # the two steps differ only in their shape parameter
        shape_key, cls = ("rise_time", SmoothStep) if kind == "step" else ("omega_n", FilteredStep)
        initial = _number(p, spec, "initial", path, default=0.0)
        final = _number(p, spec, "final", path, required=True)
        time = _number(p, spec, "time", path, required=True, nonnegative=True)
        shape = _number(p, spec, shape_key, path, required=True, positive=True)
        return None if len(p.items) > n_before else cls(initial, final, time, shape)
    if kind == "table":
        file = spec.get("file")
        if not isinstance(file, str) or not file:
            p.add(f"{path}.file", f"must be a file name, got {file!r}")
            return None
        return _read_table(p, f"{path}.file", (base_dir / file))
    # sine
    offset = _number(p, spec, "offset", path, default=0.0)
    single = {"amplitude", "omega", "phase"} & spec.keys()
    terms = []
    if "terms" in spec:
        if single:
            p.add(path, "give either 'terms' or 'amplitude'/'omega'/'phase', not both")
            return None
        raw = spec["terms"]
        if not isinstance(raw, list) or not raw:
            p.add(f"{path}.terms", "must be a non-empty array of {amplitude, omega, phase} tables")
            return None
        for i, term in enumerate(raw):
            tpath = f"{path}.terms[{i}]"
            if not isinstance(term, dict):
                p.add(tpath, f"must be a table, got {term!r}")
                continue
            _unknown_keys(p, term, {"amplitude", "omega", "phase"}, tpath)
            terms.append((_number(p, term, "amplitude", tpath, required=True),
                          _number(p, term, "omega", tpath, required=True, nonnegative=True),
                          _number(p, term, "phase", tpath, default=0.0)))
    else:
        terms.append((_number(p, spec, "amplitude", path, required=True),
                      _number(p, spec, "omega", path, required=True, nonnegative=True),
                      _number(p, spec, "phase", path, default=0.0)))
    return None if len(p.items) > n_before else Sine(tuple(terms), offset)


def parse_scenario(data: Dict[str, Any], where: str = "<scenario>", base_dir: Path = Path("."),
                   default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    p = _Problems(where)
    if not isinstance(data, dict):
        raise ScenarioError([f"{where}: must be a TOML table"])
    _unknown_keys(p, data, _TOP_KEYS, "")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0") or name in (".", ".."):
        p.add("name", f"must be a non-empty string usable as a folder name, got {name!r}")
    controller_fmu = data.get("controller_fmu", "HeliController")
    if controller_fmu not in CONTROLLER_FMUS:
        p.add("controller_fmu", f"must be one of {', '.join(CONTROLLER_FMUS)}, got {controller_fmu!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        p.add("description", f"must be a string, got {description!r}")

    sim = data.get("simulation")
    start = stop = step = interval = settle = angle_limit = None
    coupling = "gauss-seidel"
    if not isinstance(sim, dict):
        p.add("simulation", "missing (required table with stop_time and step_size)"
              if sim is None else f"must be a table, got {sim!r}")
    else:
        _unknown_keys(p, sim, _SIM_KEYS, "simulation")
        start = _number(p, sim, "start_time", "simulation", default=0.0)
        stop = _number(p, sim, "stop_time", "simulation", required=True)
        step = _number(p, sim, "step_size", "simulation", required=True, positive=True)
        interval = _number(p, sim, "output_interval", "simulation", positive=True,
                           default=None)
        settle = _number(p, sim, "settle_time", "simulation", nonnegative=True, default=None)
        angle_limit = _number(p, sim, "angle_limit", "simulation", positive=True, default=DEFAULT_ANGLE_LIMIT)
        coupling = sim.get("coupling", "gauss-seidel")
        if coupling not in COUPLINGS:
            p.add("simulation.coupling", f"must be one of {', '.join(COUPLINGS)}, got {coupling!r}")
        if start is not None and stop is not None and not stop > start:
            p.add("simulation.stop_time", f"must be greater than start_time ({start!r}), got {stop!r}")
        elif start is not None and stop is not None and step is not None:
            n = (stop - start) / step
            if n > _MAX_STEPS:
                p.add("simulation.step_size", f"gives {n:.3g} steps (more than {_MAX_STEPS:.0e})")
            elif abs(n - round(n)) > 1e-6 * max(1.0, n):
                p.add("simulation.step_size", f"{step!r} does not divide stop_time - start_time "
                                              f"({stop - start!r}) into whole steps")
            if settle is None and "settle_time" not in sim:
                settle = min(10.0, 0.5 * (stop - start))  # 10 s, or half of a shorter run
            if settle is not None and settle >= stop - start:
                p.add("simulation.settle_time", f"must be shorter than the run ({stop - start!r} s), "
                                                f"got {settle!r}")
        if step is not None and "output_interval" not in sim:
            # 10 ms when that is a whole number of steps, else every step.
            k = 0.01 / step
            interval = 0.01 if k >= 1 and abs(k - round(k)) < 1e-9 * k else step
        if step is not None and interval is not None:
            k = interval / step
            if k < 1 - 1e-9 or abs(k - round(k)) > 1e-6 * max(1.0, k):
                p.add("simulation.output_interval", f"must be a whole multiple of step_size "
                                                    f"({step!r}), got {interval!r}")

    references: Dict[str, Signal] = {}
    ref = data.get("reference", {})
    if not isinstance(ref, dict):
        p.add("reference", f"must be a table, got {ref!r}")
        ref = {}
    _unknown_keys(p, ref, set(REFERENCE_AXES), "reference")
    for axis in REFERENCE_AXES:
        spec = ref.get(axis, {"kind": "constant", "value": 0.0})
        sig = _signal(p, spec, f"reference.{axis}", base_dir, allow_none=False)
        if sig is not None:
            references[axis] = sig

    disturbances: Dict[str, Signal] = {}
    dist = data.get("disturbance", {})
    if not isinstance(dist, dict):
        p.add("disturbance", f"must be a table, got {dist!r}")
        dist = {}
    _unknown_keys(p, dist, set(DISTURBANCE_AXES), "disturbance")
    for axis in DISTURBANCE_AXES:
        spec = dist.get(axis, {"kind": "none"})
        sig = _signal(p, spec, f"disturbance.{axis}", base_dir, allow_none=True)
        if sig is not None:
            disturbances[axis] = sig

    overrides = {}
    for section in ("plant", "controller"):
        table = data.get(section, {})
        if not isinstance(table, dict):
            p.add(section, f"must be a table of parameter = value, got {table!r}")
            table = {}
        for key, value in table.items():
            if isinstance(value, (dict, list)):
                p.add(f"{section}.{key}", f"must be a single value, got {value!r}")
        overrides[section] = dict(table)

    if p.items:
        raise ScenarioError(p.items)
    return Scenario(name=name, source=None, start_time=start, stop_time=stop, step_size=step,
                    output_interval=interval, settle_time=settle, references=references,
                    disturbances=disturbances, plant=overrides["plant"],
                    controller=overrides["controller"], description=description,
                    angle_limit=angle_limit, coupling=coupling, controller_fmu=controller_fmu, data=data)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file; :class:`ScenarioError` on any problem."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{path}: no such scenario file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read ({exc})"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: invalid TOML: {exc}"]) from None
    scenario = parse_scenario(data, str(path), path.parent, default_name=path.stem)
    scenario.source = path
    return scenario


def check_overrides(scenario: Scenario, files: Dict[str, Any]) -> None:
    """Check ``[plant]`` and ``[controller]`` against the FMUs' parameters.

    ``files`` maps ``"plant"`` and ``"controller"`` to :class:`~heli_cosim.fmu.FmuFile`.
    Raises one :class:`ScenarioError` listing every unknown name, wrong type
    and out-of-range value.
    """
    from .fmu import check_value

    p = _Problems(str(scenario.source) if scenario.source else "<scenario>")
    for section in ("plant", "controller"):
        fmu = files[section]
        params = {n: fmu.variables[n] for n in fmu.names("parameter")}
        for key, value in getattr(scenario, section).items():
            if key not in params:
                p.add(f"{section}.{key}", f"{fmu.model_identifier} has no parameter {key!r}")
                continue
            message = check_value(params[key], value)
            if message:
                p.add(f"{section}.{key}", message)
    if p.items:
        raise ScenarioError(p.items)
