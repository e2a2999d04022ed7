"""The markdown report (``tools/mutation_report.md``), rendered from every stored result with the
equivalents file as it is now."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Dict, List, Optional

from .config import MODULES, RESULTS, ROOT, _norm, load_equivalents
from .mutants import Mutant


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


def _summary_rows(results: List[dict]) -> List[str]:
    """One row per module: its counts, score, run time and tests."""
    out = []
    for r in results:
        c = counts(r)
        stale = "" if hashlib.sha256((ROOT / r["path"]).read_bytes()).hexdigest() == r["sha256"] else " (stale)"
        partial = " (partial)" if r.get("partial") else ""
        if r.get("sample", 1) > 1:
            partial += f" (1 in {r['sample']} sample)"
        out.append(f"| {r['module']}{partial}{stale} | `{r['path']}` | {c['mutants']} | {c['killed']} | "
                   f"{c['equivalent']} | {c['survived']} | {c['score']:.1f} % | {r['seconds'] / 60:.1f} min | "
                   f"{', '.join('`%s`' % Path(t).name for t in r['tests'])} |")
    return out


def _module_section(r: dict, notes: dict) -> List[str]:
    """One module's section: its run, counts by operator, survivors, equivalents, stale declarations."""
    out = []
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
    return out


def _unused_declarations(results: List[dict], equivalents: dict) -> List[str]:
    """Equivalent declarations of the files run that match no mutant."""
    out = []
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
    return out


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
    out += _summary_rows(results)
    out += ["", "(stale): the file changed since its run; (partial): only some mutants were run.", ""]
    for r in results:
        out += _module_section(r, notes)
    out += _unused_declarations(results, equivalents)
    return "\n".join(out).rstrip() + "\n"


def stored_results() -> List[dict]:
    out = []
    for name in MODULES:
        path = RESULTS / f"{name}.json"
        if path.exists():
            out.append(json.loads(path.read_text()))
    return out
