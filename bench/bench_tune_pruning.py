"""The shipped rig tuning with pruning and without it, side by side in one run.

    python bench/bench_tune_pruning.py [--tune nn_rig] [--trials N] [--workers 2] [--out bench/results_pruning.md]

Runs the same tuning file (same scenarios, plants, objective, sampler and
seed) once per pruner (``none``, ``hopeless``, ``median``), each into its own
temporary folder on a fresh local dask cluster, and prints the wall time,
the trials that finished / were pruned, the runs actually simulated, the best
score and the best trial's figures; ratios are against ``none`` measured in
the same invocation.  About 30-40 minutes for the shipped budget (100 trials)
on a 2-core machine: a benchmark, not a test.

The sampler is seeded, but trials run on two workers in parallel and a
pruned trial tells the sampler something else than a finished one, so the
three studies propose different designs after the first few trials: the best
scores are what each study reached with the budget, not the same designs
scored three ways.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def study(tune: str, pruner: str, trials: int, workers: int, build: Path, out: Path) -> dict:
    from heli_cosim.build import ensure_built
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.tune import check_against_fmus, load_tune, plant_overrides, run_tune
    spec = load_tune(tune)
    spec.pruner, spec.trials = pruner, trials
    paths = ensure_built(build)
    with FmuSet(paths) as fmus:
        files = fmus.sections(spec.controller_fmu)
        check_against_fmus(spec, files)
        plants = plant_overrides(spec, files["plant"])
    started = time.perf_counter()
    summary = run_tune(spec, plants, paths, out, workers=workers, progress=False)
    wall = time.perf_counter() - started
    with open(out / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    runs = sum(int(r["runs"] or 0) for r in rows)
    best = summary.get("best") or {}
    return {"pruner": pruner, "wall_s": wall, "trials": len(rows),
            "complete": sum(r["state"] == "complete" for r in rows),
            "pruned": sum(r["state"] == "pruned" for r in rows), "runs": runs,
            "full_runs": len(rows) * spec.runs_per_trial, "best_score": best.get("score"),
            "best_trial": best.get("trial"), "best_rms_deg": best.get("worst_rms_deg"),
            "best_saturated_pct": best.get("saturated_pct"), "best_chatter_v": best.get("chatter_v")}


def table(tune: str, trials: int, workers: int, results: list, load: str = "") -> str:
    """The Markdown table of ``results`` (one dict per pruner, as ``study`` returns), ratios against
    ``none``.  The wall-time ratio depends on how the machine's load moved between the studies; the
    runs simulated do not."""
    base = next((r for r in results if r["pruner"] == "none"), results[0])
    lines = [f"# Tuning with and without pruning: {tune}, {trials} trials, {workers} workers", "",
             f"`python bench/bench_tune_pruning.py --tune {tune}`, one invocation "
             f"({load or 'its figures rendered afterwards with --results'}; {os.cpu_count()} cores). "
             "Runs: the closed-loop runs simulated; a trial without pruning "
             "runs every scenario on every plant. Wall time per run shows how the load differed between "
             "the studies; the runs simulated do not depend on it.", "",
             "| pruner | wall [s] | time / no pruning | trials (complete / pruned) | runs simulated "
             "| runs / no pruning | wall per run [s] | best score "
             "| best: worst RMS [deg], saturated [%], chatter [V] |",
             "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
    for r in results:
        lines.append(f"| {r['pruner']} | {r['wall_s']:.0f} | {r['wall_s'] / base['wall_s']:.2f} | "
                     f"{r['trials']} ({r['complete']} / {r['pruned']}) | {r['runs']} of {r['full_runs']} | "
                     f"{r['runs'] / base['runs']:.2f} | {r['wall_s'] / max(1, r['runs']):.2f} | "
                     f"{fmt(r['best_score'], '.4g')} (trial {r['best_trial']}) | {fmt(r['best_rms_deg'], '.3g')}, "
                     f"{fmt(r['best_saturated_pct'], '.2g')}, {fmt(r['best_chatter_v'], '.3g')} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", default="nn_rig")
    ap.add_argument("--trials", type=int, default=None, help="default: the file's budget")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pruners", default="none,hopeless,median")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results_pruning.md"))
    ap.add_argument("--results", metavar="LOG", help="render the table from the JSON lines an earlier "
                    "invocation printed, running nothing")
    args = ap.parse_args()
    from heli_cosim.tune import load_tune
    trials = args.trials or load_tune(args.tune).trials
    if args.results:
        try:
            lines = Path(args.results).read_text().splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise SystemExit(f"{args.results}: cannot read ({exc})") from None
        try:
            results = [json.loads(line) for line in lines if line.startswith("{")]
        except ValueError as exc:
            raise SystemExit(f"{args.results}: not the JSON lines of an invocation ({exc})") from None
        if not results:
            raise SystemExit(f"{args.results}: no study results (the JSON lines an invocation prints)")
    else:
        results = []
        with tempfile.TemporaryDirectory(prefix="bench_pruning_") as tmp:
            build = Path(tmp) / "build"
            for pruner in args.pruners.split(","):
                results.append(study(args.tune, pruner, trials, args.workers, build, Path(tmp) / pruner))
                print(json.dumps(results[-1]), flush=True)
    load = "" if args.results else "load average at the end {:.1f} / {:.1f} / {:.1f}".format(*os.getloadavg())
    text = table(args.tune, trials, args.workers, results, load)
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
