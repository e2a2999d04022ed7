"""Mutation testing of heli-cosim's control laws, nominal model, metrics, master and C plant model.

    nice -n 10 python3 tools/mutate.py lqri nn_law nominal metrics plant   # writes tools/mutation_report.md

Each mutant is one small deliberate error (a flipped operator or sign, a
comparison made strict, a pitch/yaw swap, a dropped term, a changed constant)
in one file.  The file's test selection (``MODULES`` below, ``--tests`` to
override) runs against it with ``pytest -x``; a failing test, a collection
error, a crash or a timeout kills it.  The working tree is never touched:
every worker runs in its own copy of the tree in a temporary folder, and the
mutated file is written only there (an interrupted run leaves nothing
mutated).  Results go to ``results/mutation/<module>.json``; the markdown report
(``tools/mutation_report.md``) is rendered from every stored result.
Equivalent mutants are declared, with the reason, in
``tools/mutation_equivalents.toml``.  See ``tools/README.md``.

Options: ``--list`` prints the mutants and runs nothing; ``--only N,M`` runs
those mutant numbers; ``--tests FILE ...`` replaces the module's selection;
``--jobs`` (1 or 2) parallel workers; ``--report-only`` re-renders the report.
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures
import datetime
import difflib
import hashlib
import io
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import signal
import tempfile
import threading
import time
import tokenize
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results" / "mutation"
REPORT = ROOT / "tools" / "mutation_report.md"
EQUIVALENTS = ROOT / "tools" / "mutation_equivalents.toml"
MAX_JOBS = 2  # the machine has two cores shared with others


@dataclass(frozen=True)
class Module:
    """A file to mutate and the test files that must notice (fast ones first:
    with -x a killed mutant rarely reaches the FMU-building ones)."""

    path: str
    tests: Tuple[str, ...]
    skip: Tuple[str, ...] = ()  # functions left alone (with the reason in tools/README.md)


# The per-module selection: the module's own test file, then the end-to-end files
# that exercise it through the real FMUs.  Each is "fast but sufficient": the
# law's own tests decide nearly every mutant; the FMU files catch what only shows
# inside an FMU or a closed loop.
MODULES: Dict[str, Module] = {
    "lqri": Module("fmu_src/lqri/heli_lqri_law.py", ("tests/test_lqri.py", "tests/test_defaults.py")),
    "nn_law": Module("fmu_src/controller/heli_nn_law.py",
                     ("tests/test_heli_nn_law.py", "tests/test_controller_fmu.py")),
    "nominal": Module("fmu_src/common/heli_nominal.py",
                      ("tests/test_heli_nominal.py", "tests/test_heli_nn_law.py", "tests/test_lqri.py", "tests/test_c_model.py",
                       "tests/test_plant_fmu.py")),
    "metrics": Module("heli_cosim/metrics.py", ("tests/test_metrics.py",)),
    "master": Module("heli_cosim/master.py",
                     ("tests/test_master.py", "tests/test_fmu_state_and_instances.py", "tests/test_lqri.py")),
    "plant": Module("fmu_src/plant/sources/heli_plant.c", ("tests/test_plant_fmu.py",), skip=("next_uniform",)),
}

# Pitch/yaw twins: substrings swapped in identifiers and string constants.  After
# these, an identifier whose p<->y letters (Jp/Jy, Kpy/Kyp, f_p/f_y) or 1<->2
# digits (u1/u2, m11/m22, p12/p21) swapped names another one of the same file is
# its twin too.
TWIN_WORDS = (("pitch", "yaw"), ("theta", "phi"), ("thd", "phd"))
TWIN_CALLS = (("sin", "cos"), ("min", "max"), ("floor", "ceil"))
INDEX_PAIRS = ((0, 1), (2, 3), (4, 5))  # [theta, phi, theta_dot, phi_dot, ...]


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


def _norm(text: str) -> str:
    return " ".join(text.split())


def _swap_chars(name: str, a: str, b: str) -> str:
    return name.translate(str.maketrans({a: b, b: a}))


def twins(name: str, known: set) -> List[str]:
    """The pitch/yaw (or 1/2) twins of an identifier or string."""
    out = []
    for a, b in TWIN_WORDS:
        for x, y in ((a, b), (b, a)):
            if x in name:
                out.append(name.replace(x, y))
    if not out:
        for a, b in (("p", "y"), ("1", "2")):
            cand = _swap_chars(name, a, b)
            if cand != name and cand in known:
                out.append(cand)
    for a, b in TWIN_CALLS:
        if name == a:
            out.append(b)
        elif name == b:
            out.append(a)
    return [c for c in dict.fromkeys(out) if c != name]


def _new_constant(value):
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return repr(value + 1)
    if isinstance(value, float):
        return "1.0" if value == 0.0 else repr(value * 2.0)
    return None


# ---- Python mutants ---------------------------------------------------------------------------------

_ARITH = {ast.Add: ("+", "-"), ast.Sub: ("-", "+"), ast.Mult: ("*", "/"), ast.Div: ("/", "*"),
          ast.Pow: ("**", "*")}
_COMPARE = {ast.Gt: (">", ">="), ast.GtE: (">=", ">"), ast.Lt: ("<", "<="), ast.LtE: ("<=", "<"),
            ast.Eq: ("==", "!="), ast.NotEq: ("!=", "==")}
_ATOMIC = (ast.Name, ast.Attribute, ast.Constant, ast.Call, ast.Subscript, ast.List, ast.Tuple, ast.Dict)


class _PySource:
    def __init__(self, text: str):
        self.text = text
        self.data = text.encode()
        self.lines = text.splitlines(keepends=True)
        self.starts = [0]
        for line in self.lines:
            self.starts.append(self.starts[-1] + len(line.encode()))
        self.ops = []  # (byte offset, string) of every OP token
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.OP:
                self.ops.append((self.char_to_byte(*tok.start), tok.string))

    def char_to_byte(self, row: int, col: int) -> int:
        return self.starts[row - 1] + len(self.lines[row - 1][:col].encode())

    def offset(self, row: int, col_bytes: int) -> int:
        return self.starts[row - 1] + col_bytes

    def span(self, node) -> Tuple[int, int]:
        return self.offset(node.lineno, node.col_offset), self.offset(node.end_lineno, node.end_col_offset)

    def segment(self, node) -> str:
        a, b = self.span(node)
        return self.data[a:b].decode()

    def op_between(self, a: int, b: int, symbol: str) -> Optional[int]:
        for pos, s in self.ops:
            if a <= pos < b and s == symbol:
                return pos
        return None


def _skipped_nodes(tree) -> set:
    """Nodes never mutated: docstrings, __all__, annotations, f-strings."""
    skip = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            skip.update(ast.walk(body[0]))
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            skip.update(ast.walk(node))
        if isinstance(node, ast.AnnAssign):
            skip.update(ast.walk(node.annotation))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for arg in node.args.args + node.args.kwonlyargs:
                if arg.annotation is not None:
                    skip.update(ast.walk(arg.annotation))
            if node.returns is not None:
                skip.update(ast.walk(node.returns))
        if isinstance(node, ast.JoinedStr):
            skip.update(ast.walk(node))
        if isinstance(node, ast.ImportFrom) or isinstance(node, ast.Import):
            skip.update(ast.walk(node))
    return skip


def python_mutants(text: str, skip_functions: Sequence[str] = ()) -> List[Tuple[str, int, int, str]]:
    """(operator, start, end, replacement) for every mutant of a Python file, in source order."""
    src = _PySource(text)
    tree = ast.parse(text)
    skip = _skipped_nodes(tree)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in skip_functions:
            skip.update(ast.walk(node))
    known = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            known.add(node.id)
        elif isinstance(node, ast.Attribute):
            known.add(node.attr)
        elif isinstance(node, ast.arg):
            known.add(node.arg)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            known.add(node.value)
    out = []

    def wrapped(node) -> str:
        seg = src.segment(node)
        return seg if isinstance(node, _ATOMIC) else f"({seg})"

    for node in ast.walk(tree):
        if node in skip:
            continue
        if isinstance(node, (ast.BinOp, ast.AugAssign)):
            left = node.left if isinstance(node, ast.BinOp) else node.target
            right = node.right if isinstance(node, ast.BinOp) else node.value
            pair = _ARITH.get(type(node.op))
            if pair:
                symbol, new = pair
                if isinstance(node, ast.AugAssign):
                    symbol, new = symbol + "=", new + "="
                pos = src.op_between(src.span(left)[1], src.span(right)[0], symbol)
                if pos is not None:
                    out.append(("arith", pos, pos + len(symbol), new))
            if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult, ast.Div):
                a, b = src.span(node)
                out.append(("drop", a, b, wrapped(node.left)))  # the right term / factor dropped
                # the first term (factor) of a sum (product) dropped; later ones are right operands
                kin = (ast.Add, ast.Sub) if type(node.op) is ast.Add else (ast.Mult, ast.Div)
                first = not (isinstance(node.left, ast.BinOp) and type(node.left.op) in kin)
                if type(node.op) in (ast.Add, ast.Mult) and first:
                    out.append(("drop", a, b, wrapped(node.right)))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
            a, b = src.span(node)
            out.append(("sign" if isinstance(node.op, ast.USub) else "logic", a, b, wrapped(node.operand)))
        elif isinstance(node, ast.Compare):
            prev = node.left
            for op, comp in zip(node.ops, node.comparators):
                pair = _COMPARE.get(type(op))
                if pair:
                    pos = src.op_between(src.span(prev)[1], src.span(comp)[0], pair[0])
                    if pos is not None:
                        out.append(("compare", pos, pos + len(pair[0]), pair[1]))
                prev = comp
        elif isinstance(node, ast.BoolOp) and len(node.values) >= 2:
            a, b = src.span(node)
            word = " and " if isinstance(node.op, ast.And) else " or "
            for i in range(len(node.values)):
                rest = [wrapped(v) if isinstance(v, ast.BoolOp) else src.segment(v)
                        for j, v in enumerate(node.values) if j != i]
                text_ = word.join(rest)
                out.append(("logic", a, b, text_ if len(rest) == 1 else f"({text_})"))
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            a, b = src.span(node)
            for t in twins(node.id, known):
                out.append(("swap", a, b, t))
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load):
            a, b = src.span(node)
            for t in twins(node.attr, known):
                out.append(("swap", b - len(node.attr.encode()), b, t))
        elif isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant) \
                and type(node.slice.value) is int:
            a, b = src.span(node.slice)
            for x, y in INDEX_PAIRS:
                if node.slice.value in (x, y):
                    out.append(("index", a, b, str(y if node.slice.value == x else x)))
        elif isinstance(node, ast.Constant):
            a, b = src.span(node)
            if isinstance(node.value, str):
                for t in twins(node.value, known):
                    quote = src.data[a:a + 1].decode()
                    out.append(("swap", a, b, quote + t + quote))
            else:
                new = _new_constant(node.value)
                if new is not None:
                    out.append(("const", a, b, new))
    return out


# ---- C mutants --------------------------------------------------------------------------------------

_C_TOKEN = re.compile(r"""
    (?P<comment>/\*.*?\*/|//[^\n]*)
  | (?P<pre>^[ \t]*\#(?:[^\n]|\\\n)*)
  | (?P<string>"(?:\\.|[^"\\])*"|'(?:\\.|[^'\\])*')
  | (?P<number>0[xX][0-9a-fA-F]+[uUlL]*|(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?[uUlLfF]*)
  | (?P<ident>[A-Za-z_]\w*)
  | (?P<op>>>=|<<=|->|\+\+|--|\+=|-=|\*=|/=|==|!=|>=|<=|&&|\|\||>>|<<|[-+*/%<>=!&|^~?:;,.(){}\[\]])
  | (?P<space>\s+)
""", re.S | re.M | re.X)
_C_TYPES = {"double", "int", "long", "char", "unsigned", "size_t", "void", "const", "static", "ModelData", "float"}
_C_BINARY_PREV = {")", "]"}
_C_STOP = {"+", "-", ")", "]", "}", ";", ",", "?", ":", "<", ">", "<=", ">=", "==", "!=", "&&", "||", "=",
           "+=", "-=", "*=", "/="}


def _c_tokens(text: str) -> List[Tuple[str, str, int]]:
    toks = []
    pos = 0
    while pos < len(text):
        m = _C_TOKEN.match(text, pos)
        if not m:
            raise ValueError(f"cannot tokenise C at offset {pos}: {text[pos:pos + 20]!r}")
        kind = m.lastgroup
        if kind not in ("comment", "pre", "space", "string"):
            toks.append((kind, m.group(), m.start()))
        elif kind == "string":
            toks.append((kind, m.group(), m.start()))
        pos = m.end()
    return toks


def _c_is_binary(toks, i) -> bool:
    if i == 0:
        return False
    kind, s, _ = toks[i - 1]
    if kind == "number" or s in _C_BINARY_PREV:
        return True
    return kind == "ident" and s not in _C_TYPES and s != "return"


def _c_primary_end(toks, i) -> int:
    """Index after the primary expression (with unary prefixes) starting at toks[i]."""
    while toks[i][1] in ("-", "!", "+"):
        i += 1
    if toks[i][1] == "(":
        i = _c_match(toks, i) + 1
        if i < len(toks) and toks[i][0] in ("ident", "number") or toks[i][1] == "(":  # a cast
            return _c_primary_end(toks, i)
        return i
    i += 1
    while i < len(toks) and toks[i][1] in ("(", "[", ".", "->"):
        if toks[i][1] in ("(", "["):
            i = _c_match(toks, i) + 1
        else:
            i += 2
    return i


def _c_match(toks, i) -> int:
    open_, close = toks[i][1], {"(": ")", "[": "]"}[toks[i][1]]
    depth = 0
    for j in range(i, len(toks)):
        if toks[j][1] == open_:
            depth += 1
        elif toks[j][1] == close:
            depth -= 1
            if depth == 0:
                return j
    raise ValueError("unbalanced")


def _c_term_end(toks, i) -> int:
    """Index of the token that ends the additive term starting at toks[i]."""
    j = _c_primary_end(toks, i)
    while j < len(toks) and toks[j][1] not in _C_STOP:
        if toks[j][1] in ("*", "/", "%"):
            j = _c_primary_end(toks, j + 1)
        else:
            j += 1
    return j


def _c_term_start(toks, i) -> int:
    """Index of the first token of the additive term that ends just before toks[i]."""
    depth = 0
    j = i - 1
    while j >= 0:
        s = toks[j][1]
        if s in (")", "]"):
            depth += 1
        elif s in ("(", "["):
            if depth == 0:
                return j + 1
            depth -= 1
        elif depth == 0 and (s in _C_STOP or s in ("return", "{")) and not (s in ("+", "-") and not _c_is_binary(toks, j)):
            return j + 1
        j -= 1
    return 0


def _c_in_declaration(toks, i) -> bool:
    """Whether toks[i] lies in a declaration statement (one that starts with a type keyword)."""
    j = i - 1
    while j >= 0 and toks[j][1] not in (";", "{", "}"):
        j -= 1
    return j + 1 < len(toks) and toks[j + 1][1] in _C_TYPES


def c_mutants(text: str, skip_functions: Sequence[str] = ()) -> List[Tuple[str, int, int, str]]:
    """(operator, start, end, replacement) for every mutant of a C file, in source order (character
    offsets; the C sources are ASCII).  Only code inside function bodies is mutated; hexadecimal and
    U/L-suffixed literals (the noise generator's bit constants) and array sizes are left alone."""
    toks = _c_tokens(text)
    known = {s for k, s, _ in toks if k == "ident"}
    out = []
    depth = 0
    function = None
    for i, (kind, s, pos) in enumerate(toks):
        if s == "{":
            if depth == 0:  # a function body opens: its name is the identifier before its "("
                j = i - 1
                while j > 0 and toks[j][1] != "(":
                    j -= 1
                function = toks[j - 1][1] if j > 0 else None
            depth += 1
        elif s == "}":
            depth -= 1
        if depth == 0 or kind == "string" or function in skip_functions:
            continue
        end = pos + len(s)
        prev = toks[i - 1][1] if i else ""
        if s in ("+", "-", "*", "/") and _c_is_binary(toks, i):
            out.append(("arith", pos, end, {"+": "-", "-": "+", "*": "/", "/": "*"}[s]))
            if s in ("+", "-"):
                stop = _c_term_end(toks, i + 1)
                stop_pos = toks[stop][2]
                out.append(("drop", pos, stop_pos, ""))  # the right term dropped
                first = _c_term_start(toks, i)
                before = toks[first - 1][1] if first else ""
                if s == "+" and first < i and not (before in ("+", "-") and _c_is_binary(toks, first - 1)):
                    if True:
                        out.append(("drop", toks[first][2], toks[i + 1][2], ""))  # the left term dropped
            else:
                stop = _c_primary_end(toks, i + 1)
                out.append(("drop", pos, toks[stop][2], ""))  # the right factor dropped
        elif s in ("+=", "-=", "*=", "/="):
            out.append(("arith", pos, end, {"+=": "-=", "-=": "+=", "*=": "/=", "/=": "*="}[s]))
        elif s in (">", ">=", "<", "<=", "==", "!="):
            out.append(("compare", pos, end, {">": ">=", ">=": ">", "<": "<=", "<=": "<", "==": "!=",
                                              "!=": "=="}[s]))
        elif s in ("&&", "||"):
            out.append(("logic", pos, end, "||" if s == "&&" else "&&"))
        elif s == "!":
            out.append(("logic", pos, end, ""))
        elif s == "-" and not _c_is_binary(toks, i):
            out.append(("sign", pos, end, ""))
        elif kind == "ident":
            for t in twins(s, known):
                out.append(("swap", pos, end, t))
        elif kind == "number" and not re.search(r"[xXuUlL]", s):
            if prev == "[" and _c_in_declaration(toks, i):
                continue  # an array size
            value = float(s.rstrip("fF")) if re.search(r"[.eE]", s) else int(s)
            if prev == "[" and toks[i + 1][1] == "]" and isinstance(value, int):
                for x, y in INDEX_PAIRS:
                    if value in (x, y):
                        out.append(("index", pos, end, str(y if value == x else x)))
                continue
            new = _new_constant(value)
            if isinstance(value, float) and new is not None and "." not in new and "e" not in new:
                new += ".0"
            out.append(("const", pos, end, new))
    return out


def _c_compiles(source: str, include_dir: Path, name: str) -> bool:
    path = include_dir / name
    path.write_text(source)
    proc = subprocess.run(["cc", "-fsyntax-only", "-Werror=implicit-function-declaration", f"-I{include_dir}",
                           str(path)], capture_output=True)
    return proc.returncode == 0


# ---- the mutant list --------------------------------------------------------------------------------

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


def load_equivalents(path: Path = EQUIVALENTS, table: str = "equivalent") -> Dict[Tuple[str, str, str], str]:
    """{(file, original lines, mutated lines): reason} from the equivalents file: its ``[[equivalent]]``
    entries, or with ``table="survivor"`` its ``[[survivor]]`` entries (known survivors, still counted
    as surviving, with the reason no test kills them)."""
    if not path.exists():
        return {}
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    out = {}
    for i, e in enumerate(data.get(table, [])):
        missing = [k for k in ("file", "line", "mutant", "reason") if not e.get(k)]
        if missing:
            raise SystemExit(f"{path}: {table}[{i}]: missing {', '.join(missing)}")
        out[(e["file"], _norm(e["line"]), _norm(e["mutant"]))] = e["reason"]
    return out


# ---- running ----------------------------------------------------------------------------------------

def _tree_files(root: Path) -> List[str]:
    proc = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root, capture_output=True,
                          check=True)
    return [f for f in proc.stdout.decode().split("\0") if f and (root / f).is_file()]


def _copy_tree(root: Path, target: Path) -> None:
    for rel in _tree_files(root):
        dst = target / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, dst)


_LIVE: set = set()  # running pytest servers, killed (with their process groups) on interrupt
_STOP = threading.Event()

# Third-party modules the test files import, loaded once per worker before it forks a child per
# mutant (an interpreter start with these costs seconds on a loaded machine, a fork milliseconds).
# Nothing of the project itself is imported before the fork: every mutant is imported fresh.
_PRELOAD = ("numpy", "scipy.linalg", "scipy.integrate", "fmpy", "fmpy.fmi2", "fmpy.validation",
            "fmpy.model_description", "pytest")


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the server, its child and what that started
    except ProcessLookupError:
        pass


def _serve(copy: str) -> None:
    """Worker server (``mutate.py --serve COPY``): preload, then for each job line on stdin fork a
    child that runs pytest in the copy; answer one JSON line per job."""
    import importlib
    os.chdir(copy)
    sys.path.insert(0, copy)
    for name in _PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    for line in sys.stdin:
        job = json.loads(line)
        out_path = Path(job["basetemp"] + ".out")
        t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:  # the child: its own process group, so that a timeout kills all it started
            os.setpgid(0, 0)
            fd = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            code = 3
            try:
                import pytest
                code = int(pytest.main(job["args"]))
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        status = None
        while status is None:
            done, st = os.waitpid(pid, os.WNOHANG)
            if done:
                status = st
            elif time.monotonic() - t0 > job["timeout"]:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                os.waitpid(pid, 0)
                status = "timeout"
            else:
                time.sleep(0.02)
        dt = time.monotonic() - t0
        rc = "timeout" if status == "timeout" else (-os.WTERMSIG(status) if os.WIFSIGNALED(status)
                                                  else os.WEXITSTATUS(status))
        text = out_path.read_text(errors="replace") if out_path.exists() else ""
        print(json.dumps({"rc": rc, "seconds": dt, "output": text[-20000:]}), flush=True)


class _Worker:
    """One tree copy and its pytest server."""

    def __init__(self, copy: Path):
        self.copy = copy
        # No plugin autoloading: the selections use none, and scanning the installed distributions'
        # entry points (pytest-benchmark, hypothesis, ...) costs more than most test files.  One BLAS
        # thread: the server forks after numpy is loaded.
        env = dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1", PYTEST_DISABLE_PLUGIN_AUTOLOAD="1",
                   OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--serve", str(copy)],
                                     cwd=copy, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     start_new_session=True)
        _LIVE.add(self.proc)

    def pytest(self, tests: Sequence[str], timeout: float, marker: str) -> Tuple[str, float, str]:
        """Run the selection: ("survived" | "killed" | "timeout" | "crash" | "error", seconds, detail)."""
        basetemp = str(self.copy.parent / (self.copy.name + "_pytest"))
        args = ["-x", "-q", "-p", "no:cacheprovider", "--basetemp", basetemp, "-m", marker, *tests]
        self.proc.stdin.write(json.dumps({"args": args, "timeout": timeout, "basetemp": basetemp}) + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise SystemExit(f"the pytest server of {self.copy} ended unexpectedly")
        r = json.loads(answer)
        rc, dt, text = r["rc"], r["seconds"], r["output"]
        if rc == "timeout":
            return "timeout", dt, f"no result after {timeout:.0f} s"
        failed = re.findall(r"^(?:FAILED|ERROR) (.+?)(?: - .*)?$", text, re.M)
        detail = failed[0] if failed else text.strip().splitlines()[-1] if text.strip() else ""
        if rc == 0:
            return "survived", dt, ""
        if rc in (1, 2):
            return "killed", dt, detail
        if rc < 0:
            return "crash", dt, f"signal {-rc}"
        if rc == 5:
            return "error", dt, "no tests collected"
        return "crash", dt, f"pytest exit {rc}: {detail}"

    def close(self) -> None:
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            _kill(self.proc)
        _LIVE.discard(self.proc)


def run_module(name: str, jobs: int, tests: Optional[Sequence[str]], only: Optional[set],
               marker: str, log, previous: Optional[dict] = None, sample: int = 1) -> dict:
    """Run a module's mutants.  With ``previous`` (a stored result of the same file), only the
    mutants that were not killed then are run again; the killed ones keep their result (tests are
    only ever added, so a killed mutant stays killed)."""
    module = MODULES[name]
    mutants, invalid = list_mutants(name)
    if only:
        mutants = [m for m in mutants if m.number in only]
    if sample > 1:
        mutants = [m for m in mutants if m.number % sample == 1]
    carried = []
    if previous is not None:
        if previous["sha256"] != hashlib.sha256((ROOT / module.path).read_bytes()).hexdigest():
            raise SystemExit(f"{name}: the stored result is of another version of {module.path}; run it in full")
        dead = {(r["before"], r["after"], r["start"]): r for r in previous["mutants"]
                if r["status"] in ("killed", "timeout", "crash")}
        carried = [dict(dead[(m.before, m.after, m.start)], number=m.number) for m in mutants
                   if (m.before, m.after, m.start) in dead]
        mutants = [m for m in mutants if (m.before, m.after, m.start) not in dead]
        log(f"{name}: {len(carried)} mutants killed in the run of {previous['date']} kept, {len(mutants)} re-run")
    tests = list(tests or module.tests)
    equivalents = load_equivalents()
    original = (ROOT / module.path).read_bytes()
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"mutate_{name}_") as tmp:
        copies = []
        for w in range(max(1, min(jobs, MAX_JOBS, len(mutants) or 1))):
            copy = Path(tmp) / f"tree{w}"
            _copy_tree(ROOT, copy)
            copies.append(_Worker(copy))
        status, baseline, detail = copies[0].pytest(tests, 3600, marker)
        if status != "survived":
            raise SystemExit(f"{name}: the unmutated tests do not pass ({status}: {detail})")
        timeout = max(60.0, 4.0 * baseline)
        log(f"{name}: {len(mutants)} mutants ({invalid} invalid dropped), selection {' '.join(tests)}, "
            f"baseline {baseline:.1f} s, timeout {timeout:.0f} s, {len(copies)} worker(s)")
        free: "queue.Queue[_Worker]" = queue.Queue()
        for c in copies:
            free.put(c)

        def one(m: Mutant) -> Optional[dict]:
            if _STOP.is_set():
                return None
            worker = free.get()
            target = worker.copy / module.path
            try:
                target.write_bytes(m.apply(original))
                status, dt, detail = worker.pytest(tests, timeout, marker)
            finally:
                target.write_bytes(original)
                free.put(worker)
            row = asdict(m)
            row.update(status=status, seconds=round(dt, 2), detail=detail)
            eq = equivalents.get((module.path, *m.key()))
            if eq is not None:
                row["equivalent"] = eq
            log(f"  #{m.number:3d} {m.operator:7s} line {m.line:4d}: {status:8s} {dt:5.1f} s  {detail[:90]}")
            return row

        pool = concurrent.futures.ThreadPoolExecutor(len(copies))
        try:
            rows = [r for r in pool.map(one, mutants) if r is not None]
        except BaseException:  # interrupted: stop the workers, then the temporary trees are removed
            _STOP.set()
            for proc in list(_LIVE):
                _kill(proc)
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown()
        for w in copies:
            w.close()
    equivalents_now = equivalents
    for row in carried:
        row.pop("equivalent", None)
        eq = equivalents_now.get((module.path, _norm(row["before"]), _norm(row["after"])))
        if eq is not None:
            row["equivalent"] = eq
    rows = sorted(rows + carried, key=lambda r: r["number"])
    seconds = time.monotonic() - t_start
    if previous is not None:
        seconds += previous["seconds"]  # the time the whole list took, over both runs
    return {"module": name, "path": module.path, "tests": tests, "marker": marker,
            "sha256": hashlib.sha256(original).hexdigest(), "commit": _commit(), "dirty": _dirty(),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "seconds": round(seconds, 1), "baseline_seconds": round(baseline, 1), "invalid": invalid,
            "partial": bool(only), "sample": sample, "incremental": previous is not None and (previous.get("incremental") or
                                                                              previous["date"]),
            "mutants": rows}


def _commit() -> str:
    p = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return p.stdout.strip()


def _dirty() -> bool:
    p = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                       text=True)
    return bool(p.stdout.strip())


# ---- the report -------------------------------------------------------------------------------------

def apply_equivalents(result: dict, equivalents: Optional[dict] = None) -> dict:
    """Mark each mutant with its declaration in the equivalents file as it is now (declaring a
    survivor equivalent needs no new run)."""
    equivalents = load_equivalents() if equivalents is None else equivalents
    for row in result["mutants"]:
        row.pop("equivalent", None)
        reason = equivalents.get((result["path"], _norm(row["before"]), _norm(row["after"])))
        if reason is not None:
            row["equivalent"] = reason
    return result


def counts(result: dict) -> dict:
    rows = result["mutants"]
    killed = sum(r["status"] in ("killed", "timeout", "crash") for r in rows)
    equivalent = sum(r["status"] == "survived" and "equivalent" in r for r in rows)
    survived = sum(r["status"] == "survived" and "equivalent" not in r for r in rows)
    errors = sum(r["status"] == "error" for r in rows)
    scored = len(rows) - equivalent - errors
    return dict(mutants=len(rows), killed=killed, equivalent=equivalent, survived=survived, errors=errors,
                score=100.0 * killed / scored if scored else 100.0)


def _diff(row: dict) -> str:
    before, after = row["before"].splitlines(), row["after"].splitlines()
    lines = [f"-{x}" for x in before] + [f"+{x}" for x in after]
    return "\n".join(lines)


def render_report(results: List[dict]) -> str:
    equivalents = load_equivalents()
    notes = load_equivalents(table="survivor")
    results = [apply_equivalents(r, equivalents) for r in results]
    out = ["# Mutation testing report", "",
           "Generated by `nice -n 10 python3 tools/mutate.py MODULE ...` (see tools/README.md). "
           "Score = killed / (mutants - equivalent). A mutant is killed when its test selection "
           "fails, errors, crashes or times out with `pytest -x`.", "",
           "| module | file | mutants | killed | equivalent | survived | score | run time | tests |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in results:
        c = counts(r)
        stale = "" if hashlib.sha256((ROOT / r["path"]).read_bytes()).hexdigest() == r["sha256"] else " (stale)"
        partial = " (partial)" if r.get("partial") else ""
        if r.get("sample", 1) > 1:
            partial += f" (1 in {r['sample']} sample)"
        out.append(f"| {r['module']}{partial}{stale} | `{r['path']}` | {c['mutants']} | {c['killed']} | "
                   f"{c['equivalent']} | {c['survived']} | {c['score']:.1f} % | {r['seconds'] / 60:.1f} min | "
                   f"{', '.join('`%s`' % Path(t).name for t in r['tests'])} |")
    out += ["", "(stale): the file changed since its run; (partial): only some mutants were run.", ""]
    for r in results:
        c = counts(r)
        ops: Dict[str, List[int]] = {}
        for row in r["mutants"]:
            o = ops.setdefault(row["operator"], [0, 0])
            o[0] += 1
            o[1] += row["status"] != "survived"
        out += [f"## {r['module']}: `{r['path']}`", "",
                f"Run {r['date']} on {r['commit']}{' (with uncommitted changes)' if r['dirty'] else ''}, "
                f"{r['seconds'] / 60:.1f} min (the selection alone: {r['baseline_seconds']:.1f} s), "
                f"tests `{' '.join(r['tests'])}` with `-m \"{r['marker']}\"`. "
                f"{r['invalid']} generated mutants did not compile or parse and are not counted."
                + (f" Incremental: the mutants killed in the full run of {r['incremental']} were not run again "
                   "(tests are only added), the others were." if r.get("incremental") else ""), "",
                "| mutants | killed | equivalent | survived | score |", "| ---: | ---: | ---: | ---: | ---: |",
                f"| {c['mutants']} | {c['killed']} | {c['equivalent']} | {c['survived']} | {c['score']:.1f} % |", "",
                "By operator (killed / mutants): " + ", ".join(f"{k} {v[1]}/{v[0]}" for k, v in sorted(ops.items())),
                ""]
        surv = [row for row in r["mutants"] if row["status"] == "survived" and "equivalent" not in row]
        out += [f"### Surviving ({len(surv)})", ""]
        if not surv:
            out += ["None.", ""]
        for row in surv:
            note = notes.get((r["path"], _norm(row["before"]), _norm(row["after"])))
            out += [f"- #{row['number']} `{r['path']}:{row['line']}` ({row['operator']})"
                    + (f": {note}" if note else ""), "", "  ```diff",
                    *("  " + x for x in _diff(row).splitlines()), "  ```", ""]
        eq = [row for row in r["mutants"] if row["status"] == "survived" and "equivalent" in row]
        out += [f"### Equivalent ({len(eq)})", ""]
        if not eq:
            out += ["None.", ""]
        for row in eq:
            out += [f"- #{row['number']} `{r['path']}:{row['line']}` ({row['operator']}): {row['equivalent']}", "",
                    "  ```diff", *("  " + x for x in _diff(row).splitlines()), "  ```", ""]
        # A declaration names a text, which may stand twice in a file (the master's guard before the loop
        # and after each step): it is stale only when no mutant it names survives.
        needed = {(_norm(row["before"]), _norm(row["after"])) for row in r["mutants"]
                  if row["status"] == "survived" and "equivalent" in row}
        stale_eq = [row for row in r["mutants"] if row["status"] != "survived" and "equivalent" in row
                    and (_norm(row["before"]), _norm(row["after"])) not in needed]
        if stale_eq:
            out += ["### Declared equivalent but killed (remove the declaration)", ""]
            out += [f"- #{row['number']} `{r['path']}:{row['line']}`: killed by {row['detail']}" for row in stale_eq]
            out.append("")
        errs = [row for row in r["mutants"] if row["status"] == "error"]
        if errs:
            out += ["### Errors (not counted)", ""]
            out += [f"- #{row['number']} `{r['path']}:{row['line']}`: {row['detail']}" for row in errs]
            out.append("")
    unused = set(equivalents)
    for r in results:
        for row in r["mutants"]:
            unused.discard((r["path"], *Mutant(**{k: row[k] for k in ("number", "operator", "line", "start", "end",
                                                                       "replacement", "before", "after")}).key()))
    run_paths = {r["path"] for r in results}
    unused = [k for k in unused if k[0] in run_paths]
    if unused:
        out += ["## Equivalent declarations that match no mutant", ""]
        out += [f"- `{f}`: `{b}` -> `{a}`" for f, b, a in sorted(unused)]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def stored_results() -> List[dict]:
    out = []
    for name in MODULES:
        path = RESULTS / f"{name}.json"
        if path.exists():
            out.append(json.loads(path.read_text()))
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--serve"]:
        _serve(argv[1])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("modules", nargs="*", help=f"modules to mutate ({', '.join(MODULES)}); default: all")
    parser.add_argument("--list", action="store_true", help="print the mutants and run nothing")
    parser.add_argument("--only", help="comma-separated mutant numbers to run (a partial result)")
    parser.add_argument("--tests", nargs="+", help="test files (or node ids) replacing the module's selection")
    parser.add_argument("--marker", default="not slow", help='pytest -m expression (default: "not slow")')
    parser.add_argument("--jobs", type=int, default=MAX_JOBS, help=f"parallel workers, at most {MAX_JOBS}")
    parser.add_argument("--sample", type=int, default=1, metavar="K",
                        help="run every K-th mutant only (numbers 1, 1 + K, ...): a quick estimate")
    parser.add_argument("--survivors-only", action="store_true",
                        help="re-run only the mutants that the stored result of the same file did not kill")
    parser.add_argument("--report-only", action="store_true", help="re-render the report from stored results")
    parser.add_argument("--report", type=Path, default=REPORT, help="markdown report path")
    args = parser.parse_args(argv)
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        print(f"mutate: unknown module(s) {', '.join(unknown)}; known: {', '.join(MODULES)}", file=sys.stderr)
        return 2
    if not 1 <= args.jobs <= MAX_JOBS:
        print(f"mutate: --jobs must be 1..{MAX_JOBS}", file=sys.stderr)
        return 2
    names = args.modules or list(MODULES)
    if args.list:
        for name in names:
            mutants, invalid = list_mutants(name)
            print(f"{name}: {len(mutants)} mutants of {MODULES[name].path} ({invalid} invalid dropped)")
            for m in mutants:
                print(f"  #{m.number:3d} {m.operator:7s} line {m.line:4d}: {_norm(m.before)[:70]!s}")
                print(f"  {'':33s}-> {_norm(m.after)[:70]!s}")
        return 0
    if not args.report_only:
        signal.signal(signal.SIGTERM, signal.default_int_handler)  # a terminated run cleans up like Ctrl-C
        niceness = os.nice(0)
        if niceness < 10:
            os.nice(10 - niceness)  # the workers inherit it
        RESULTS.mkdir(parents=True, exist_ok=True)
        only = {int(x) for x in args.only.split(",")} if args.only else None

        def log(msg):
            print(msg, flush=True)

        for name in names:
            previous = None
            if args.survivors_only:
                stored = RESULTS / f"{name}.json"
                if not stored.exists():
                    print(f"mutate: {name}: no stored result to continue ({stored})", file=sys.stderr)
                    return 2
                previous = json.loads(stored.read_text())
            result = run_module(name, args.jobs, args.tests, only, args.marker, log, previous, args.sample)
            c = counts(apply_equivalents(result))
            log(f"{name}: {c['killed']}/{c['mutants']} killed, {c['equivalent']} equivalent, {c['survived']} "
                f"survived: {c['score']:.1f} % in {result['seconds'] / 60:.1f} min")
            target = RESULTS / (f"{name}.partial.json" if only else f"{name}.json")
            target.write_text(json.dumps(result, indent=1))
    args.report.write_text(render_report(stored_results()), encoding="utf-8")
    print(f"report: {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
