"""A module's numbered mutant list: generated in source order, duplicates dropped, and the ones that do
not parse (Python) or compile (C) dropped before the run."""

from __future__ import annotations

import ast
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import List, Tuple

from .c_mutators import c_mutants
from .config import MODULES, ROOT, _norm
from .mutators import python_mutants


@dataclass
class Mutant:
    number: int
    operator: str
    line: int  # 1-based, of the first changed character
    start: int  # byte offsets into the file
    end: int
    replacement: str
    before: str = ""  # the changed lines, original
    after: str = ""  # the changed lines, mutated

    def apply(self, source: bytes) -> bytes:
        return source[:self.start] + self.replacement.encode() + source[self.end:]

    def key(self) -> Tuple[str, str]:
        return _norm(self.before), _norm(self.after)


def _c_compiles(source: str, include_dir: Path, name: str) -> bool:
    path = include_dir / name
    path.write_text(source)
    proc = subprocess.run(["cc", "-fsyntax-only", "-Werror=implicit-function-declaration", f"-I{include_dir}",
                           str(path)], capture_output=True)
    return proc.returncode == 0


def list_mutants(name: str, root: Path = ROOT) -> Tuple[List[Mutant], int]:
    """The deterministic mutant list of a module (source order, duplicates and invalid ones dropped),
    and how many did not compile (C) or parse (Python)."""
    module = MODULES[name]
    path = root / module.path
    original = path.read_bytes()
    text = original.decode()
    c = path.suffix == ".c"
    raw = (c_mutants if c else python_mutants)(text, module.skip)
    raw.sort(key=lambda m: (m[1], m[2], m[0], m[3]))
    # A name swapped twice on one line says little more than once: keep the first.
    once, kept = set(), []
    for m in raw:
        if m[0] == "swap":
            k = (text.encode()[:m[1]].count(b"\n"), text.encode()[m[1]:m[2]], m[3])
            if k in once:
                continue
            once.add(k)
        kept.append(m)
    raw = kept
    seen = {original}
    mutants, invalid = [], 0
    include = None
    tmp = None
    if c:
        tmp = tempfile.TemporaryDirectory(prefix="mutate_c_")
        include = _assemble_headers(path.parent, Path(tmp.name))
    try:
        for op, a, b, rep in raw:
            m = Mutant(0, op, text.encode()[:a].count(b"\n") + 1, a, b, rep)
            mutated = m.apply(original)
            if mutated in seen:
                continue
            seen.add(mutated)
            if c:
                ok = _c_compiles(mutated.decode(), include, path.name)
            else:
                try:
                    ast.parse(mutated)
                    ok = True
                except SyntaxError:
                    ok = False
            if not ok:
                invalid += 1
                continue
            m.number = len(mutants) + 1
            m.before, m.after = _changed_lines(original, mutated, a)
            mutants.append(m)
    finally:
        if tmp:
            tmp.cleanup()
    return mutants, invalid


def _assemble_headers(source_dir: Path, tmp: Path) -> Path:
    """The build's own assembly of a C model's sources and headers (table1.h, FMI 2.0 headers: the
    model's C is the same for both FMI versions, the compile check needs one)."""
    sys.path.insert(0, str(ROOT))
    from heli_cosim.build import _assemble_c_sources
    return _assemble_c_sources(source_dir, tmp / "fmu", 2)


def _changed_lines(original: bytes, mutated: bytes, start: int) -> Tuple[str, str]:
    a = original.decode().splitlines()
    b = mutated.decode().splitlines()
    first = original[:start].count(b"\n")
    extra = len(b) - len(a)
    last_a = first
    while last_a < len(a) and (last_a - first) < 50:
        if a[last_a + 1:] == b[last_a + 1 + extra:]:
            break
        last_a += 1
    return "\n".join(a[first:last_a + 1]), "\n".join(b[first:last_a + 1 + extra])
