"""Key paths into a scenario's TOML structure: ``plant.Ma``,
``disturbance.yaw.terms[0].amplitude``.  Pure functions on dicts and lists."""

from __future__ import annotations

from typing import Any, List, Optional

__all__ = ["split", "get", "assign", "path_problem", "SECTIONS"]

SECTIONS = ("simulation", "reference", "disturbance", "plant", "controller", "controller_fmu")


def split(path: str) -> List[Any]:
    """``"a.b[2].c"`` -> ``["a", "b", 2, "c"]`` (``ValueError`` on a bad index)."""
    parts: List[Any] = []
    for token in path.split("."):
        while "[" in token and token.endswith("]"):
            name, _, rest = token.partition("[")
            if name:
                parts.append(name)
            idx, _, tail = rest.partition("]")
            parts.append(int(idx))
            token = tail
        if token:
            parts.append(token)
    return parts


def get(data, path: str):
    """The value at ``path`` (``KeyError`` / ``IndexError`` / ``TypeError`` when absent)."""
    node = data
    for part in split(path):
        node = node[part]
    return node


def assign(data, path: str, value) -> None:
    """Set the value at ``path``, creating missing tables (not list items)."""
    parts = split(path)
    node = data
    for part in parts[:-1]:
        if isinstance(part, int):
            node = node[part]
        else:
            node = node.setdefault(part, {})
    node[parts[-1]] = value


def path_problem(path: str) -> Optional[str]:
    """Why ``path`` cannot be a sweep key, or ``None``."""
    try:
        parts = split(path)
    except ValueError:
        return "is not a key path like plant.Ma or disturbance.yaw.terms[0].amplitude"
    if parts == ["controller_fmu"]:
        return None
    if len(parts) < 2 or parts[0] not in SECTIONS:
        return f"must start with one of {', '.join(SECTIONS)} (e.g. plant.Ma)"
    return None
