"""The validation toolkit shared by scenario, sweep and run-folder readers.

A :class:`Problems` collects every problem of one input, each as
``WHERE: key.path: message``, and raises them together as one
:class:`~heli_cosim.errors.InputError`.  Its typed readers return the value,
or ``None`` (and record why) when it is unusable, so a validator can go on
and report the next problem.  :func:`check_value` and
:func:`check_parameters` check FMU parameter values against the declared
type and range of the model description, before any FMU call.

Nothing here evaluates input as code, and nothing here writes.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional

from .errors import InputError

__all__ = ["Problems", "read_toml", "open_input", "name_problem", "check_value", "check_parameters", "is_number",
           "ABSURD", "MAX_NAME_LENGTH", "MAX_NAME_BYTES", "NAME_MAX_BYTES", "INT32_MIN", "INT32_MAX"]

ABSURD = 1e12  # a time, gain or amplitude beyond this is a typo, not an experiment
MAX_NAME_LENGTH = 100  # characters of a scenario or sweep name (it becomes a folder name)
NAME_MAX_BYTES = 255  # bytes of one path component (NAME_MAX of Linux, macOS and Windows file systems)
# A name's bytes, leaving room for the longest file name made from it:
# ".<name>.ssp.<pid, up to 7 digits>.<8 random characters>.part" (27 bytes more).
MAX_NAME_BYTES = NAME_MAX_BYTES - len(".") - len(".ssp") - len(".4194304.") - 8 - len(".part")
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1  # fmi2Integer
MAX_INPUT_BYTES = 2 ** 20  # a scenario, sweep or tuning file is text of a few kB


def is_number(v: Any) -> bool:
    """A TOML int or float (``bool`` is not a number here)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def name_problem(name: Any, suffix: str = "") -> Optional[str]:
    """Why ``name`` cannot name a run, sweep or tune folder, or ``None``.

    ``suffix`` is what a name is extended by before it is used (a tune's best
    design is the scenario ``<name>_best``): the extended name must pass too.
    File systems limit a name to :data:`NAME_MAX_BYTES` bytes, not characters:
    the name in UTF-8 must leave room for the longest file name made from it
    (``.<name>.ssp.<pid>.<random>.part``, the temporary file of the default
    SSP package)."""
    if (not isinstance(name, str) or not name or name in (".", "..") or len(name + suffix) > MAX_NAME_LENGTH
            or any(c in name for c in "/\\") or any(ord(c) < 32 or ord(c) == 127 for c in name)):
        room = f" (with '{suffix}' appended, as it will be)" if suffix else ""
        return (f"must be a non-empty string usable as a folder name (at most {MAX_NAME_LENGTH - len(suffix)} "
                f"characters{room}, no '/', '\\' or control characters, not '.' or '..'), got {name!r}"[:400])
    try:
        size = len((name + suffix).encode("utf-8"))
    except UnicodeEncodeError:
        return f"must be text that can be written as a file name (a lone surrogate in {name!r})"
    if size > MAX_NAME_BYTES:
        return (f"is {size} bytes in UTF-8{' with ' + repr(suffix) if suffix else ''}: a file name may have "
                f"{NAME_MAX_BYTES} bytes, and files named after it need {NAME_MAX_BYTES - MAX_NAME_BYTES} of them; "
                f"use at most {MAX_NAME_BYTES - len(suffix)} bytes (here {len(name)} characters)")
    return None


class Problems:
    """Every problem found in one input (``where``: usually the file)."""

    def __init__(self, where: str):
        self.where = where
        self.items: List[str] = []

    def add(self, path: str, message: str) -> None:
        """Record ``message`` for the key path ``path`` (empty: the whole input)."""
        self.items.append(f"{self.where}: {path}: {message}" if path else f"{self.where}: {message}")

    def extend(self, messages: Iterable[str]) -> None:
        """Record messages that already carry their location."""
        self.items.extend(messages)

    def __len__(self) -> int:
        return len(self.items)

    def raise_if_any(self, limit: int = 50) -> None:
        """Raise one :class:`InputError` with every problem (at most ``limit`` lines)."""
        if self.items:
            shown = self.items[:limit]
            if len(self.items) > limit:
                shown.append(f"... and {len(self.items) - limit} more")
            raise InputError(shown)

    # -- typed readers -----------------------------------------------------------
    def unknown_keys(self, table: dict, allowed: Iterable[str], path: str) -> None:
        allowed = set(allowed)
        for key in table:
            if key not in allowed:
                self.add(f"{path}.{key}" if path else key, f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def number(self, table: dict, key: str, path: str, *, required: bool = False,
               default: Optional[float] = None, positive: bool = False,
               nonnegative: bool = False) -> Optional[float]:
        """A finite float of sensible magnitude (|x| <= 1e12)."""
        where = f"{path}.{key}" if path else key
        if key not in table:
            if required:
                self.add(where, "missing (required)")
            return default
        v = table[key]
        if not is_number(v):
            self.add(where, f"must be a number, got {v!r}")
            return None
        try:
            v = float(v)
        except OverflowError:  # a TOML integer beyond the float range
            self.add(where, f"magnitude of an integer of {len(str(abs(table[key])))} digits is absurd (> {ABSURD:g})")
            return None
        if not math.isfinite(v):
            self.add(where, f"must be finite, got {v!r}")
            return None
        if abs(v) > ABSURD:
            self.add(where, f"magnitude {v!r} is absurd (> {ABSURD:g})")
            return None
        if positive and not v > 0:
            self.add(where, f"must be > 0, got {v!r}")
            return None
        if nonnegative and v < 0:
            self.add(where, f"must be >= 0, got {v!r}")
            return None
        return v

    def integer(self, table: dict, key: str, path: str, *, default: Optional[int] = None,
                minimum: int = INT32_MIN, maximum: int = INT32_MAX) -> Optional[int]:
        """An integer in [minimum, maximum]."""
        where = f"{path}.{key}" if path else key
        if key not in table:
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, int) or not minimum <= v <= maximum:
            self.add(where, f"must be an integer from {minimum} to {maximum}, got {v!r}")
            return None
        return v

    def _of_type(self, table: dict, key: str, path: str, default, kind: type, what: str):
        v = table.get(key, default)
        if v is not None and not isinstance(v, kind):
            self.add(f"{path}.{key}" if path else key, f"must be {what}, got {v!r}")
            return None
        return v

    def boolean(self, table: dict, key: str, path: str, *, default: Optional[bool] = None) -> Optional[bool]:
        return self._of_type(table, key, path, default, bool, "true or false")

    def choice(self, table: dict, key: str, path: str, choices: Iterable[str], *, default: str) -> Optional[str]:
        where = f"{path}.{key}" if path else key
        choices = tuple(choices)
        v = table.get(key, default)
        if v not in choices:
            self.add(where, f"must be one of {', '.join(choices)}, got {v!r}")
            return None
        return v

    def table(self, data: dict, key: str, path: str, *, default: Optional[dict] = None,
              what: str = "a table") -> Optional[dict]:
        return self._of_type(data, key, path, default, dict, what)

    def name(self, value: Any, path: str = "name", suffix: str = "") -> Optional[str]:
        problem = name_problem(value, suffix)
        if problem:
            self.add(path, problem)
            return None
        return value


def read_toml(path, what: str) -> Dict[str, Any]:
    """Parse a TOML file; :class:`InputError` naming the file when it cannot.

    ``what`` names the kind of file in the message ("scenario", "sweep"). A
    UTF-8 byte-order mark is accepted.
    """
    path = Path(path)
    if path.exists() and not path.is_file() and not path.is_dir():
        raise InputError([f"{path}: not a regular file"])
    if path.is_file() and path.stat().st_size > MAX_INPUT_BYTES:
        raise InputError([f"{path}: larger than {MAX_INPUT_BYTES // 2 ** 20} MiB; not a {what} file"])
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError([f"{path}: no such {what} file"]) from None
    except IsADirectoryError:
        raise InputError([f"{path}: is a folder, not a {what} file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError([f"{path}: cannot read ({exc})"]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError([f"{path}: invalid TOML: {exc}"]) from None


def open_input(path, what: str, allowed_keys: Iterable[str]):
    """Read a TOML input file and start its validation: (data, problems, name),
    the unknown top-level keys and the ``name`` (default: the file name)
    already checked."""
    path = Path(path)
    data = read_toml(path, what)
    p = Problems(str(path))
    p.unknown_keys(data, allowed_keys, "")
    return data, p, p.name(data.get("name", path.stem))


def typed_value(var, value: Any) -> Any:
    """``value`` as the FMU holds a parameter of ``var``'s type (fmpy gives start values as text)."""
    if var.type == "Boolean":
        return value if isinstance(value, bool) else str(value).strip().lower() in ("true", "1")
    if var.type == "Integer":
        return int(value)
    if var.type == "String":
        return value
    return float(value)


def check_value(var, value: Any) -> Optional[str]:
    """A message when ``value`` is not acceptable for the model variable ``var``
    (:class:`heli_cosim.fmu.Variable`: type, finiteness, 32-bit range, min/max),
    else ``None``."""
    if var.type == "Boolean":
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if var.type == "Integer":
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {value!r}"
        if not INT32_MIN <= value <= INT32_MAX:
            return f"must fit a 32-bit fmi2Integer ({INT32_MIN} to {INT32_MAX}), got {value!r}"
    elif var.type == "Real":
        if not is_number(value):
            return f"must be a number, got {value!r}"
        try:
            finite = math.isfinite(value)
        except OverflowError:
            finite = False
        if not finite:
            return f"must be finite, got {value!r}"
    else:
        return None if isinstance(value, str) else f"must be a string, got {value!r}"
    if var.min is not None and value < var.min:
        return f"must be >= {var.min:g}, got {value!r}"
    if var.max is not None and value > var.max:
        return f"must be <= {var.max:g}, got {value!r}"
    return None


def check_parameters(problems: Problems, section: str, values: Dict[str, Any], fmu) -> None:
    """Check ``values`` (parameter name -> value) against the parameters of the
    :class:`~heli_cosim.fmu.FmuFile` ``fmu``; problems are named ``section.NAME``."""
    params = {n: fmu.variables[n] for n in fmu.names("parameter")}
    for key, value in values.items():
        if key not in params:
            problems.add(f"{section}.{key}", f"{fmu.model_identifier} has no parameter {key!r}")
            continue
        message = check_value(params[key], value)
        if message:
            problems.add(f"{section}.{key}", message)
