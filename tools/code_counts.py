"""Print the structural counts the renovation issues are measured by.

Functions over a length limit, function-level imports of the package's own
modules (and how many re-import a name the module already imports at its
top), import cycles among the package's modules, and the lines of the
largest modules named.  Standard library only; reads source, imports nothing
of the project.

    python3 tools/code_counts.py [--limit 60] [--list]
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path
from typing import Dict, Iterator, List, Set, Tuple

# The reasons a function may import one of the package's own modules: to defer a heavy
# third-party import (matplotlib, optuna, dask, fmpy, scipy) or to break an import cycle.
REASONS = ("heavy", "cycle")
ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "heli_cosim"
# Where functions are counted: the package, the FMUs' Python sources, the tools and the benches.
FUNCTION_TREES = ("heli_cosim", "fmu_src", "tools", "bench")


def _python_files(tree: str) -> List[Path]:
    return sorted(p for p in (ROOT / tree).rglob("*.py") if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _functions(tree: ast.AST) -> Iterator[ast.AST]:
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def long_functions(limit: int, trees=FUNCTION_TREES) -> Tuple[int, List[Tuple[str, int, str]]]:
    """(how many functions there are, the (file, lines, name) of those over ``limit`` lines)."""
    total, long = 0, []
    for tree in trees:
        for path in _python_files(tree):
            for fn in _functions(ast.parse(path.read_text(encoding="utf-8"))):
                total += 1
                lines = fn.end_lineno - fn.lineno + 1
                if lines > limit:
                    long.append((str(path.relative_to(ROOT)), lines, fn.name))
    return total, sorted(long, key=lambda row: -row[1])


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` names."""
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _own_targets(module: str, is_package: bool, node: ast.AST, known: Set[str]) -> List[Tuple[str, str]]:
    """The (module, name) pairs of the package's own modules an import statement binds."""
    found = []
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name.split(".")[0] == PACKAGE:
                found.append((alias.name, alias.asname or alias.name))
    elif isinstance(node, ast.ImportFrom):
        source = _resolve(module, is_package, node)
        if source.split(".")[0] != PACKAGE:
            return found
        for alias in node.names:
            sub = f"{source}.{alias.name}"
            target = sub if sub in known else source
            found.append((target, alias.asname or alias.name))
    return found


def import_graph() -> Dict[str, dict]:
    """Per package module: its top-level and function-level imports of the package's own modules."""
    paths = {_module_name(p): p for p in _python_files(PACKAGE)}
    known = set(paths)
    info = {}
    for module, path in paths.items():
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        tree = ast.parse(text)
        is_package = path.name == "__init__.py"
        top, top_names, nested = set(), set(), []
        for node in tree.body:
            for target, name in _own_targets(module, is_package, node, known):
                top.add(target)
                top_names.add((target, name))
        for fn in _functions(tree):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    targets = _own_targets(module, is_package, node, known)
                    if targets:
                        span = " ".join(lines[node.lineno - 1:node.end_lineno])
                        reason = next((r for r in REASONS if f"# {r}" in span), "")
                        nested.append((node.lineno, targets, reason))
        # Nested functions are walked once per enclosing function: count each statement once.
        nested = sorted({(line, tuple(t), reason) for line, t, reason in nested})
        info[module] = {"top": top, "top_names": top_names, "nested": nested}
    return info


def cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _edges(info: Dict[str, dict], with_nested: bool) -> Dict[str, Set[str]]:
    graph = {}
    for module, entry in info.items():
        targets = set(entry["top"])
        if with_nested:
            targets |= {t for _, pairs, _ in entry["nested"] for t, _ in pairs}
        # A package's submodule importing the package itself is not an edge worth a cycle.
        graph[module] = {t for t in targets if t != module and not module.startswith(t + ".")}
    return graph


# Facts that have one home, and where a second copy of each was once written by hand
# (file, regular expression): every match is a duplicate.
DUPLICATED_FACTS = {
    "windup ratio (metrics.WINDUP_RATIO)": [("heli_cosim/reproduce/render.py", r"\b10 \* "),
                                            ("heli_cosim/reproduce/render.py", r"ten times"),
                                            ("heli_cosim/verdict.py", r"ten times")],
    "--fmi choices of run (names.FMI_VERSIONS)": [("heli_cosim/cli_parser.py", r"RUN_FMI_CHOICES = \(\"")],
    "coupling description (results.COUPLING_TEXT)": [("docs/cli.md", r"Gauss.Seidel, controller first")],
    "unused _META (c_model.py)": [("heli_cosim/c_model.py", r"^_META = ")],
    "printed design (heli_nn_law.PRINTED)": [("tests/test_heli_nn_law.py", r"PRINTED == dict\(")],
    "default gamma (heli_nn_law.LawParameters)": [("docs/interfaces.md", r"0\.00399"),
                                                 ("scenarios/tuning/README.md", r"0\.00399")],
}


def duplicated_facts() -> List[Tuple[str, int]]:
    """(fact, how many hand-written copies remain) for each of ``DUPLICATED_FACTS``."""
    import re
    out = []
    for fact, places in DUPLICATED_FACTS.items():
        count = 0
        for relative, pattern in places:
            path = ROOT / relative
            if path.exists():
                # A table generated from the FMUs (python3 -m heli_cosim.interfaces) is no copy by hand.
                text = re.sub(r"<!-- the variables of .*?<!-- end of the variables of [^>]*-->", "",
                              path.read_text(encoding="utf-8"), flags=re.DOTALL)
                count += len(re.findall(pattern, text, re.MULTILINE))
        out.append((fact, count))
    return out


def _lines(relative: str) -> int:
    path = ROOT / relative
    if path.is_dir():
        return max((len(p.read_text(encoding="utf-8").splitlines()), str(p.relative_to(ROOT)))
                   for p in _python_files(relative))
    return len(path.read_text(encoding="utf-8").splitlines()) if path.exists() else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=60, help="function length limit in lines (default 60)")
    parser.add_argument("--list", action="store_true", help="list the long functions and nested imports")
    args = parser.parse_args(argv)

    for trees in (FUNCTION_TREES[:2], FUNCTION_TREES[2:]):
        total, long = long_functions(args.limit, trees)
        print(f"functions over {args.limit} lines: {len(long)} of {total} ({', '.join(trees)})")
        if args.list:
            for path, lines, name in long:
                print(f"    {lines:4d}  {path}:{name}")

    info = import_graph()
    nested_count = sum(len(e["nested"]) for e in info.values())
    reimports, modules_reimporting = 0, set()
    for module, entry in info.items():
        for _, pairs, _ in entry["nested"]:
            if any(target in entry["top"] for target, _ in pairs):
                reimports += 1
                modules_reimporting.add(module)
    unexplained = sum(1 for e in info.values() for *_, reason in e["nested"] if not reason)
    print(f"function-level imports of {PACKAGE}'s own modules: {nested_count} "
          f"({reimports} re-import a top-level import, in {len(modules_reimporting)} modules; "
          f"{unexplained} without a reason comment: {' / '.join('# ' + r for r in REASONS)})")
    if args.list:
        for module, entry in sorted(info.items()):
            for line, pairs, reason in entry["nested"]:
                print(f"    {module}:{line}  " + ", ".join(f"{t} as {n}" for t, n in pairs)
                      + (f"  # {reason}" if reason else ""))

    for label, with_nested in (("top-level imports", False), ("all imports", True)):
        found = cycles(_edges(info, with_nested))
        print(f"import cycles ({label}): {len(found)}" + "".join(f"\n    {' <-> '.join(c)}" for c in found))

    facts = duplicated_facts()
    print(f"duplicated facts: {sum(1 for _, n in facts if n)} of {len(facts)} "
          f"({sum(n for _, n in facts)} hand-written copies)")
    if args.list:
        for fact, n in facts:
            print(f"    {n:3d}  {fact}")

    print(f"lines of heli_cosim/reproduce/render.py: {_lines('heli_cosim/reproduce/render.py')}")
    if (ROOT / "tools" / "mutate").is_dir():
        lines, name = _lines("tools/mutate")
        print(f"lines of mutate's largest module: {lines} ({name})")
    else:
        print(f"lines of mutate's largest module: {_lines('tools/mutate.py')} (tools/mutate.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
