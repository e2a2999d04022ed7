"""Writing the TOML subset scenario files use: tables, strings, booleans,
integers, floats (shortest round-trip form), arrays of those and of inline
tables.  Enough to write a runnable scenario back; not a general writer."""

from __future__ import annotations

import json
import math
from typing import Any, Dict, List

__all__ = ["dumps"]


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def dumps(data: Dict[str, Any], header: str = "") -> str:
    """``data`` (a parsed scenario) as TOML text, ``header`` as leading comment lines."""
    lines: List[str] = [f"# {line}" if line else "#" for line in header.splitlines()]
    tables = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append(([k], v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    while tables:
        path, table = tables.pop(0)
        inner = [(path + [k], v) for k, v in table.items() if isinstance(v, dict)]
        scalars = [(k, v) for k, v in table.items() if not isinstance(v, dict)]
        if scalars or not inner:
            lines += ["", "[" + ".".join(_key(p) for p in path) + "]"]
            lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars]
        tables = inner + tables
    return "\n".join(lines) + "\n"
