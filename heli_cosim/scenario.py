"""Scenario files (TOML): parsing and validation.

The format is documented key by key in ``scenarios/README.md``.  Validation
collects every problem, each as ``FILE: key.path: message``, and raises one
:class:`~heli_cosim.errors.InputError` holding them all; nothing is evaluated as code.
Parameter overrides are checked against the FMUs' model descriptions by
:func:`check_overrides` (names, types, min/max), before any FMU is
instantiated.
"""

from __future__ import annotations

import copy
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Union

from .errors import InputError
from . import keypaths
from .errors import DeprecatedSpelling
from .names import (AXES, CONTROLLER_FMUS, DEFAULT_CONTROLLER, DEFAULT_FMI_VERSION, FMI_VERSIONS,
                    SHARED_CONTROLLER_PARAMETERS, twin_of)
from .paths import SCENARIO_ROOT
from .signals import Constant, FilteredStep, Signal, Sine, SmoothStep, Table, Zero
from .validation import Problems, check_parameters, read_toml

__all__ = ["Scenario", "load_scenario", "parse_scenario", "derive", "check_overrides", "resolve_scenario_path",
           "COUPLINGS", "fmi_version_problem", "fmi_version_of", "with_fmi_version", "on_fmi_version"]

REFERENCE_AXES = AXES  # [reference.pitch] and [reference.yaw], as [disturbance.pitch] and [disturbance.yaw]
DISTURBANCE_AXES = AXES
# Deprecated spellings, still read (with a notice).
_OLD_REFERENCE_AXES = {"theta": "pitch", "phi": "yaw"}
_TOP_KEYS = {"name", "description", "controller_fmu", "simulation", "reference", "disturbance", "plant",
             "controller"}
_SIM_KEYS = {"start_time", "stop_time", "step_size", "output_interval", "settle_time", "angle_limit",
             "coupling", "fmi_version"}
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
MIN_STEP = 1e-9  # [s] shortest communication step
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
    controller_fmu: str = DEFAULT_CONTROLLER  # which controller FMU: HeliController or HeliLQRI
    coupling: str = "gauss-seidel"  # or "jacobi" (see heli_cosim.master)
    fmi_version: int = DEFAULT_FMI_VERSION  # the FMI version of the FMUs it runs on: 2 or 3
    data: Dict[str, Any] = field(default_factory=dict)  # the file's content, for the summary
    where: str = ""  # what messages about it name: the file, and the run of a study

    @property
    def location(self) -> str:
        """The scenario's place in messages (``FILE`` or ``FILE (run 3)``)."""
        return self.where or (str(self.source) if self.source else "<scenario>")

    @property
    def n_steps(self) -> int:
        """Number of communication steps from start to stop."""
        return int(round((self.stop_time - self.start_time) / self.step_size))

    @property
    def record_every(self) -> int:
        """Communication steps between two recorded samples."""
        return int(round(self.output_interval / self.step_size))


MAX_TABLE_BYTES = 64 * 2 ** 20  # a table file beyond this is not a signal
_TABLE_HEADERS = ("time", "value", "value_dot", "value_ddot")


def _table_rows(p: Problems, path: str, file: Path) -> Optional[List[List[str]]]:
    """The rows of a numeric CSV table file.  Messages name the file, never
    quote its content."""
    name = repr(str(file))
    if file.suffix.lower() != ".csv":
        p.add(path, f"table file {name} must be a .csv file")
        return None
    if not file.is_file():
        p.add(path, f"table file {name} not found" if not file.exists() else f"table file {name} is not a regular file")
        return None
    if file.stat().st_size > MAX_TABLE_BYTES:
        p.add(path, f"table file {name} is larger than {MAX_TABLE_BYTES // 2 ** 20} MiB")
        return None
    try:
        with open(file, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        p.add(path, f"cannot read {name} as a numeric CSV table ({reason})")
        return None
    if not rows:
        p.add(path, f"{name} is empty")
        return None
    return rows


def _read_table(p: Problems, path: str, file: Path) -> Optional[Table]:
    rows = _table_rows(p, path, file)
    if rows is None:
        return None
    name = repr(str(file))
    header = [h.strip() for h in rows[0]]
    if header[:2] != ["time", "value"] or any(h not in _TABLE_HEADERS for h in header) or len(set(header)) != len(header):
        p.add(path, f"{name}: the first line must be the header 'time,value', optionally followed by "
                    "'value_dot', 'value_ddot'")
        return None
    columns: Dict[str, List[float]] = {h: [] for h in header}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            p.add(path, f"{name} line {lineno}: {len(row)} fields, expected {len(header)}")
            return None
        for h, text in zip(header, row):
            try:
                value = float(text)
            except ValueError:
                p.add(path, f"{name} line {lineno}: {h} is not a number")
                return None
            if not math.isfinite(value) or abs(value) > 1e12:
                p.add(path, f"{name} line {lineno}: {h} is not finite or absurdly large (> 1e12)")
                return None
            columns[h].append(value)
    times = columns["time"]
    if len(times) < 2:
        p.add(path, f"{name} needs at least two rows")
        return None
    if any(b <= a for a, b in zip(times, times[1:])):
        p.add(path, f"{name}: time must be strictly increasing")
        return None
    return Table.from_columns(times, columns["value"], columns.get("value_dot"),
                              columns.get("value_ddot"))


def _signal(p: Problems, spec: Any, path: str, base_dir: Path, allow_none: bool) -> Optional[Signal]:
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
    p.unknown_keys(spec, required | optional | {"kind"}, path)
    n_before = len(p.items)
    if kind == "none":
        return Zero()
    if kind == "constant":
        v = p.number(spec, "value", path, required=True)
        return None if len(p.items) > n_before else Constant(v)
    if kind in ("step", "filtered_step"):
        # the two steps differ only in their shape parameter
        shape_key, cls = ("rise_time", SmoothStep) if kind == "step" else ("omega_n", FilteredStep)
        initial = p.number(spec, "initial", path, default=0.0)
        final = p.number(spec, "final", path, required=True)
        time = p.number(spec, "time", path, required=True, nonnegative=True)
        shape = p.number(spec, shape_key, path, required=True, positive=True)
        return None if len(p.items) > n_before else cls(initial, final, time, shape)
    if kind == "table":
        file = spec.get("file")
        if not isinstance(file, str) or not file:
            p.add(f"{path}.file", f"must be a file name, got {file!r}")
            return None
        return _read_table(p, f"{path}.file", (base_dir / file))
    # sine
    offset = p.number(spec, "offset", path, default=0.0)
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
            p.unknown_keys(term, {"amplitude", "omega", "phase"}, tpath)
            terms.append((p.number(term, "amplitude", tpath, required=True),
                          p.number(term, "omega", tpath, required=True, nonnegative=True),
                          p.number(term, "phase", tpath, default=0.0)))
    else:
        terms.append((p.number(spec, "amplitude", path, required=True),
                      p.number(spec, "omega", path, required=True, nonnegative=True),
                      p.number(spec, "phase", path, default=0.0)))
    return None if len(p.items) > n_before else Sine(tuple(terms), offset)


def fmi_version_problem(value: Any) -> Optional[str]:
    """Why ``value`` is not a ``simulation.fmi_version`` (the integer 2 or 3), or None."""
    if isinstance(value, bool) or not isinstance(value, int) or value not in FMI_VERSIONS:
        return (f"must be {' or '.join(map(str, FMI_VERSIONS))} (the FMI version of the FMUs to run), "
                f"got {value!r}")
    return None


def fmi_version_of(data: Mapping[str, Any], where: str = "<scenario>") -> int:
    """The FMI version a scenario's parsed TOML runs on: its
    ``simulation.fmi_version``, else 2.  A bad value is an
    :class:`~heli_cosim.errors.InputError` naming ``where`` and the key, as
    the scenario's own validation names it."""
    sim = data.get("simulation") if isinstance(data, Mapping) else None
    if not isinstance(sim, Mapping) or "fmi_version" not in sim:
        return DEFAULT_FMI_VERSION
    problem = fmi_version_problem(sim["fmi_version"])
    if problem:
        raise InputError([f"{where}: simulation.fmi_version: {problem}"])
    return sim["fmi_version"]


def with_fmi_version(data: Mapping[str, Any], version: int) -> Dict[str, Any]:
    """A scenario's parsed TOML made to run on FMI ``version`` (a ``--fmi``
    option overriding the file).  The key is written only when the version
    differs from the one the data states (or implies: 2), so a file run on
    its own version keeps its content, and with it a sweep's run keys and a
    study's fingerprint.  ``data`` is not changed."""
    if fmi_version_problem(version):
        raise ValueError(f"FMI version must be 2 or 3, got {version!r}")
    out = dict(data)
    sim = out.get("simulation")
    stated = sim.get("fmi_version", DEFAULT_FMI_VERSION) if isinstance(sim, Mapping) else DEFAULT_FMI_VERSION
    if stated != version:
        out["simulation"] = {**(sim if isinstance(sim, Mapping) else {}), "fmi_version": version}
    return out


def on_fmi_version(scenario: Scenario, version: int) -> Scenario:
    """``scenario`` to run on FMI ``version`` (2 or 3): a copy, its
    ``fmi_version`` and its data (what summary.json records) set."""
    import dataclasses
    return dataclasses.replace(scenario, fmi_version=int(version), data=with_fmi_version(scenario.data, version))


def _simulation(p: Problems, data: Dict[str, Any]) -> Dict[str, Any]:
    """The [simulation] table: times [s], the divergence guard [rad], the coupling, the FMI version."""
    out: Dict[str, Any] = {"start_time": None, "stop_time": None, "step_size": None, "output_interval": None,
                           "settle_time": None, "angle_limit": None, "coupling": "gauss-seidel",
                           "fmi_version": DEFAULT_FMI_VERSION}
    sim = data.get("simulation")
    if not isinstance(sim, dict):
        p.add("simulation", "missing (required table with stop_time and step_size)"
              if sim is None else f"must be a table, got {sim!r}")
        return out
    p.unknown_keys(sim, _SIM_KEYS, "simulation")
    start = p.number(sim, "start_time", "simulation", default=0.0)
    stop = p.number(sim, "stop_time", "simulation", required=True)
    step = p.number(sim, "step_size", "simulation", required=True, positive=True)
    if step is not None and step < MIN_STEP:
        p.add("simulation.step_size", f"must be at least {MIN_STEP:g} s, got {step!r}")
        step = None
    interval = p.number(sim, "output_interval", "simulation", positive=True, default=None)
    settle = p.number(sim, "settle_time", "simulation", nonnegative=True, default=None)
    out["angle_limit"] = p.number(sim, "angle_limit", "simulation", positive=True, default=DEFAULT_ANGLE_LIMIT)
    out["coupling"] = p.choice(sim, "coupling", "simulation", COUPLINGS, default="gauss-seidel")
    if "fmi_version" in sim:
        problem = fmi_version_problem(sim["fmi_version"])
        if problem:
            p.add("simulation.fmi_version", problem)
        else:
            out["fmi_version"] = sim["fmi_version"]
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
            settle = start + min(10.0, 0.5 * (stop - start))  # 10 s into the run, or half of a shorter run
        if settle is not None and settle >= stop:
            p.add("simulation.settle_time", f"must be shorter than the run (it ends at stop_time = {stop!r} s), "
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
        elif start is not None and stop is not None and stop > start and settle is not None and settle < stop:
            _check_settle_sample(p, start, stop, step, interval, settle, "settle_time" in sim)
    out.update(start_time=start, stop_time=stop, step_size=step, output_interval=interval, settle_time=settle)
    return out


def last_recorded_time(start: float, stop: float, step: float, interval: float) -> float:
    """The time [s] of the last row a complete run records: the master records
    every ``interval / step``-th communication point from ``start`` on, before
    ``stop`` (heli_cosim.master)."""
    n_steps = int(round((stop - start) / step))
    every = max(1, int(round(interval / step)))
    return start + ((max(n_steps, 1) - 1) // every) * every * step


def _check_settle_sample(p: Problems, start: float, stop: float, step: float, interval: float, settle: float,
                         given: bool) -> None:
    """A run's metrics use the recorded rows at t >= settle_time: a scenario
    that records none after it would run to the end and judge nothing."""
    last = last_recorded_time(start, stop, step, interval)
    if last >= settle - 1e-12:
        return
    what = f"{settle!r}" if given else f"{settle!r} (the default)"
    p.add("simulation.settle_time", f"{what} leaves no recorded sample to judge: rows are recorded every "
                                    f"output_interval = {interval!r} s from start_time, the last at t = {last:.12g} s; "
                                    f"set settle_time <= {last:.12g} or record more often")


def _signals(p: Problems, data: Dict[str, Any], section: str, axes, default: Dict[str, Any],
             base_dir: Path, allow_none: bool) -> Dict[str, Signal]:
    """The signals of [reference] or [disturbance], one per axis."""
    table = data.get(section, {})
    if not isinstance(table, dict):
        p.add(section, f"must be a table, got {table!r}")
        table = {}
    p.unknown_keys(table, set(axes), section)
    out: Dict[str, Signal] = {}
    for axis in axes:
        sig = _signal(p, table.get(axis, default), f"{section}.{axis}", base_dir, allow_none=allow_none)
        if sig is not None:
            out[axis] = sig
    return out


def _overrides(p: Problems, data: Dict[str, Any], section: str) -> Dict[str, Any]:
    """[plant] or [controller]: parameter name = single value (checked against the FMU later)."""
    table = data.get(section, {})
    if not isinstance(table, dict):
        p.add(section, f"must be a table of parameter = value, got {table!r}")
        return {}
    for key, value in table.items():
        if isinstance(value, (dict, list)):
            p.add(f"{section}.{key}", f"must be a single value, got {value!r}")
    return dict(table)


def _upgrade(p: Problems, data: Dict[str, Any], where: str) -> Dict[str, Any]:
    """``data`` in this release's spelling: ``[reference.theta]`` / ``[reference.phi]``
    become ``[reference.pitch]`` / ``[reference.yaw]``, each with a
    :class:`~heli_cosim.errors.DeprecatedSpelling` warning (the CLI prints it
    as a notice).  A file that spells one axis both ways is a problem."""
    import warnings
    ref = data.get("reference")
    if not isinstance(ref, dict) or not set(_OLD_REFERENCE_AXES) & set(ref):
        return data
    new_ref = {}
    for key, value in ref.items():
        axis = _OLD_REFERENCE_AXES.get(key)
        if axis is None:
            new_ref.setdefault(key, value)
            continue
        if axis in ref:
            p.add(f"reference.{key}", f"the same axis as reference.{axis}; give one of them")
            continue
        warnings.warn(f"{where}: reference.{key}: a deprecated spelling, read as reference.{axis} "
                      f"(write [reference.{axis}]; the old one will not be read by the next release)",
                      DeprecatedSpelling, stacklevel=4)
        new_ref[axis] = value
    return {**data, "reference": new_ref}


def parse_scenario(data: Dict[str, Any], where: str = "<scenario>", base_dir: Path = Path("."),
                   default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML); one
    :class:`~heli_cosim.errors.InputError` lists every problem."""
    p = Problems(where)
    if not isinstance(data, dict):
        raise InputError([f"{where}: must be a TOML table"])
    data = _upgrade(p, data, where)
    p.unknown_keys(data, _TOP_KEYS, "")
    name = p.name(data.get("name", default_name))
    controller_fmu = p.choice(data, "controller_fmu", "", CONTROLLER_FMUS, default=DEFAULT_CONTROLLER)
    description = data.get("description", "")
    if not isinstance(description, str):
        p.add("description", f"must be a string, got {description!r}")
    elif any((ord(c) < 32 and c not in "\t\n\r") or 0xFFFE <= ord(c) <= 0xFFFF or 0xD800 <= ord(c) <= 0xDFFF
             for c in description):
        p.add("description", "must not contain control characters (they cannot be written to XML)")
    sim = _simulation(p, data)
    references = _signals(p, data, "reference", REFERENCE_AXES, {"kind": "constant", "value": 0.0}, base_dir,
                          allow_none=False)
    disturbances = _signals(p, data, "disturbance", DISTURBANCE_AXES, {"kind": "none"}, base_dir,
                            allow_none=True)
    plant, controller = _overrides(p, data, "plant"), _overrides(p, data, "controller")
    p.raise_if_any()
    return Scenario(name=name, source=None, references=references, disturbances=disturbances, plant=plant,
                    controller=controller, description=description, controller_fmu=controller_fmu, data=data,
                    where=where, **sim)


def _law_of(controller) -> Any:
    """The Python twin of a controller FMU name (the law it runs), or the name itself when it is none."""
    try:
        return twin_of(controller, "python")
    except ValueError:
        return controller


def derive(base: Union[Scenario, Mapping[str, Any]], *, name: Optional[str] = None,
           controller_fmu: Optional[str] = None, controller: Optional[Mapping[str, Any]] = None,
           plant: Optional[Mapping[str, Any]] = None, simulation: Optional[Mapping[str, Any]] = None,
           assign: Optional[Mapping[str, Any]] = None, angle_limit: Optional[float] = None,
           where: Optional[str] = None, base_dir: Optional[Path] = None,
           default_name: Optional[str] = None) -> Scenario:
    """A scenario derived from ``base`` (a :class:`Scenario`, or a scenario's
    parsed TOML with ``where`` and ``base_dir``), validated like a file.

    The one rule for every derivation (reproduce, sweep and tune all derive
    their runs here):

    * ``base`` is deep-copied and never changed;
    * ``controller_fmu`` selects the controller; when it is another controller
      than the base's, the base's ``[controller]`` values are kept only for the
      parameters every controller declares (``S_max`` and the nominal model
      ``*_nom``): the others belong to the other controller's design.  A
      controller's C twin (``names.C_TWINS``) runs the same law with the same
      variables: between twins every value is kept;
    * ``simulation``, ``plant`` and ``controller`` are ``key = value`` overlays
      on the base's tables (the overlay wins);
    * ``assign`` sets ``"key.path" = value`` pairs last (a sweep's grid and
      samples), creating missing tables;
    * ``angle_limit`` is a study's divergence guard [rad]: it applies when
      neither the base nor the overlays set ``simulation.angle_limit``
      (a scenario's own guard is kept);
    * ``name`` renames the result; ``default_name`` names it only when the
      base has no name.

    Raises :class:`~heli_cosim.errors.InputError` listing every problem;
    a key path that cannot be set is one of them.
    """
    if not isinstance(base, (Scenario, Mapping)):
        hint = "; read a file with load_scenario(path) first" if isinstance(base, (str, Path)) else ""
        raise TypeError(f"derive(): base must be a Scenario or a scenario's parsed TOML (a mapping), got "
                        f"{type(base).__name__} {base!r}"[:200] + hint)
    for arg, value in (("controller", controller), ("plant", plant), ("simulation", simulation), ("assign", assign)):
        if value is not None and not isinstance(value, Mapping):
            raise TypeError(f"derive(): {arg} must be a mapping of key = value, got {type(value).__name__}")
    for arg, value in (("name", name), ("controller_fmu", controller_fmu), ("default_name", default_name)):
        if value is not None and not isinstance(value, str):
            raise TypeError(f"derive(): {arg} must be a string, got {type(value).__name__}")
    if isinstance(base, Scenario):
        data = copy.deepcopy(base.data)
        where = where or (str(base.source) if base.source else "<scenario>")
        base_dir = base_dir or (base.source.parent if base.source else Path("."))
        default_name = default_name or base.name
    else:
        data = copy.deepcopy(dict(base))
        where, base_dir = where or "<scenario>", base_dir or Path(".")
        default_name = default_name or "scenario"
    # In this release's spelling before anything is set: a sweep's "reference.pitch.amplitude"
    # applies to a base written with [reference.theta] (a file that spells an axis both
    # ways is left as it is, for parse_scenario to report).
    spelled = Problems(where)
    upgraded = _upgrade(spelled, data, where)
    if not spelled.items:
        data = upgraded
    if name is not None:
        data["name"] = name
    if controller_fmu is not None and controller_fmu != data.get("controller_fmu", DEFAULT_CONTROLLER):
        same_law = _law_of(controller_fmu) == _law_of(data.get("controller_fmu", DEFAULT_CONTROLLER))
        data["controller_fmu"] = controller_fmu
        kept = data.get("controller", {})
        if isinstance(kept, dict) and not same_law:  # a C twin takes its Python twin's whole design
            data["controller"] = {k: v for k, v in kept.items() if k in SHARED_CONTROLLER_PARAMETERS}
    for section, overlay in (("simulation", simulation), ("plant", plant), ("controller", controller)):
        if overlay:
            table = data.get(section, {})
            data[section] = {**(table if isinstance(table, dict) else {}), **overlay}
    for key, value in (assign or {}).items():
        try:
            keypaths.assign(data, key, value)
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise InputError([f"{where}: {key}: cannot be set in this scenario ({type(exc).__name__}: {exc})"]) \
                from None
    if angle_limit is not None:
        sim = data.get("simulation")
        if isinstance(sim, dict) and "angle_limit" not in sim:
            data["simulation"] = {**sim, "angle_limit": angle_limit}
    scenario = parse_scenario(data, where, Path(base_dir), default_name)
    if isinstance(base, Scenario):
        scenario.source = base.source
    return scenario


def shipped_scenarios_dir() -> Path:
    """The folder of the scenario files that come with heli-cosim (a checkout's
    ``scenarios/``, or the installed package's copy)."""
    return SCENARIO_ROOT


def resolve_scenario_path(name_or_path, folder: str = "") -> Path:
    """An input file: the path itself when it exists or names a folder or file
    explicitly, else the shipped file of that name in the shipped scenarios'
    ``folder`` (``paper_case1``; ``robustness`` in ``sweeps``; ``nn_robust``
    in ``tuning``)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    shipped = shipped_scenarios_dir() / folder / f"{path.name}.toml"
    return shipped if shipped.is_file() else path


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file (or a shipped scenario by name);
    :class:`~heli_cosim.errors.InputError` on any problem."""
    path = resolve_scenario_path(path)
    data = read_toml(path, "scenario")
    scenario = parse_scenario(data, str(path), path.parent, default_name=path.stem)
    scenario.source, scenario.where = path, ""
    return scenario


def check_overrides(scenario: Scenario, files: Dict[str, Any]) -> None:
    """Check ``[plant]`` and ``[controller]`` against the FMUs' parameters.

    ``files`` maps ``"plant"`` and ``"controller"`` to :class:`~heli_cosim.fmu.FmuFile`.
    Raises one :class:`~heli_cosim.errors.InputError` listing every unknown
    name, wrong type and out-of-range value.
    """
    p = Problems(scenario.location)
    for section in ("plant", "controller"):
        check_parameters(p, section, getattr(scenario, section), files[section])
    p.raise_if_any()
