"""The C mutation operators, on a small tokenizer of the model's source: the same operators as the
Python ones where C has them."""

from __future__ import annotations

import re
from typing import List, Sequence, Tuple

from .mutators import INDEX_PAIRS, _new_constant, twins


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
