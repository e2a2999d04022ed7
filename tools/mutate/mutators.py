"""The Python mutation operators, on the AST of a source and replaced as text (see tools/README.md,
"Operators"), and the pitch/yaw twin rules the C operators share."""

from __future__ import annotations

import ast
import io
import tokenize
from typing import List, Optional, Sequence, Tuple


# Pitch/yaw twins: substrings swapped in identifiers and string constants.  After
# these, an identifier whose p<->y letters (Jp/Jy, Kpy/Kyp, f_p/f_y) or 1<->2
# digits (u1/u2, m11/m22, p12/p21) swapped names another one of the same file is
# its twin too.
TWIN_WORDS = (("pitch", "yaw"), ("theta", "phi"), ("thd", "phd"))
TWIN_CALLS = (("sin", "cos"), ("min", "max"), ("floor", "ceil"))
INDEX_PAIRS = ((0, 1), (2, 3), (4, 5))  # [theta, phi, theta_dot, phi_dot, ...]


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
