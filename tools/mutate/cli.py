"""The command line of ``python3 tools/mutate.py`` / ``python3 -m tools.mutate``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import signal
from pathlib import Path

from . import __doc__ as _PACKAGE_DOC
from .config import MODULES, REPORT, RESULTS, _norm
from .mutants import list_mutants
from .report import apply_equivalents, counts, render_report, stored_results
from .runner import _serve, run_module


def _print_list(names) -> None:
    """``--list``: every mutant of ``names``, numbered, before -> after."""
    for name in names:
        mutants, invalid = list_mutants(name)
        print(f"{name}: {len(mutants)} mutants of {MODULES[name].path} ({invalid} invalid dropped)")
        for m in mutants:
            print(f"  #{m.number:3d} {m.operator:7s} line {m.line:4d}: {_norm(m.before)[:70]!s}")
            print(f"  {'':33s}-> {_norm(m.after)[:70]!s}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--serve"]:
        _serve(argv[1])
        return 0
    parser = argparse.ArgumentParser(description=_PACKAGE_DOC.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("modules", nargs="*", help=f"modules to mutate ({', '.join(MODULES)}); default: all")
    parser.add_argument("--list", action="store_true", help="print the mutants and run nothing")
    parser.add_argument("--only", help="comma-separated mutant numbers to run (a partial result)")
    parser.add_argument("--tests", nargs="+", help="test files (or node ids) replacing the module's selection")
    parser.add_argument("--marker", default="not slow", help='pytest -m expression (default: "not slow")')
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="parallel workers (default: the machine's cores, %(default)s)")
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
    if args.jobs < 1:
        print("mutate: --jobs must be at least 1", file=sys.stderr)
        return 2
    names = args.modules or list(MODULES)
    if args.list:
        _print_list(names)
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

