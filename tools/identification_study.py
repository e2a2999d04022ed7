"""The identification study: docs/identification.md's table, regenerated.

For every simulated rig (plant x sensors x lag) it runs the whole path on the
real FMUs: `excite`'s experiment (60 s, the rig's current design in closed
loop, logged at 1 kHz), the identification told Ma, la and Jy (the measured
mass, centre-of-mass distance and yaw inertia), then the paper's references
on the true plant with the same design twice: its nominal model from the
identification, and from the wrong rig (Table 1 on the Quanser-type rigs, the
Quanser rig on Table 1's plant).  Printed and written: the error of every
estimate, whether the truth lies in its 95 % interval (the coverage), the
validation fit, the lag's error, the time, the tracking.

    python tools/identification_study.py                 # the full study (72 cases; about an hour on 2 cores)
    python tools/identification_study.py --reduced       # 11 cases
    python tools/identification_study.py --reduced --random 10 --workers 2   # 18 cases: docs/identification.md
    python tools/identification_study.py --workers 2 --docs docs/identification.md

Run from the checkout's root.  The Markdown is written only when every case
has run (atomically).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

NAMES = ("Jp", "Jy", "Ma", "la", "Dp", "Dy", "Kpp", "Kpy", "Kyp", "Kyy")
ESTIMATED = ("Jp", "Dp", "Dy", "Kpp", "Kpy", "Kyp", "Kyy")
FIXED = ("Ma", "la", "Jy")
LAGS = (0.0, 0.03, 0.1)  # [s]


def _quanser():
    from heli_cosim.scenario import load_scenario
    return load_scenario(ROOT / "scenarios" / "quanser_2dof.toml").data


HOLD_SHARE = 0.75  # a random plant whose pitch motor needs more of V_max than this to hold it level is redrawn
TUNE_TRIALS, TUNE_SAMPLES = 24, 3  # the per-case tune: RIG_tuning.toml as identify writes it, on this budget


def hold_share(plant) -> float:
    """The share of V_max (24 V) the pitch motor needs to hold the pitch level with the yaw motor off."""
    return plant["Ma"] * 9.81 * plant["la"] / plant["Kpp"] / 24.0


def random_plants(n: int, rng, quanser):
    """``n`` plants, each parameter uniform within +-50 % of the Quanser rig's,
    redrawn while the pitch motor cannot hold the pitch level within
    HOLD_SHARE of V_max (no rig is built that way: Quanser's needs 52 %); also
    how many draws were redrawn."""
    plants, redrawn = [], 0
    while len(plants) < n:
        p = {k: quanser[k] * rng.uniform(0.5, 1.5) for k in NAMES}
        if hold_share(p) > HOLD_SHARE:
            redrawn += 1
            continue
        plants.append(p)
    return plants, redrawn


def cases(reduced: bool, n_random: int, seed: int):
    """(label, plant parameters, sensors, lag, noise, which design) of every case; and the redrawn random plants."""
    from heli_cosim.build import nominal_table1
    t1 = {n: nominal_table1()[n] for n in NAMES}
    q = {n: float(_quanser()["plant"][n]) for n in NAMES}
    rng = np.random.default_rng(seed)
    randoms, redrawn = random_plants(n_random, rng, q)
    out = []
    sensors = ("rig", "ideal")
    for label, plant, design in [("Table 1", t1, "table1"), ("Quanser", q, "quanser")] + \
            [(f"random {i + 1}", p, "quanser") for i, p in enumerate(randoms)]:
        for s in sensors:
            for lag in LAGS:
                if reduced and label.startswith("random") and (s == "ideal" or lag != LAGS[int(label.split()[1]) % 3]):
                    continue
                if reduced and not label.startswith("random") and s == "ideal" and lag != 0.03:
                    continue
                noise = float(rng.uniform(1e-4, 3e-4)) if s == "rig" else 0.0
                out.append((label, plant, s, lag, noise, design))
    return out, redrawn


def _tuned_design(tmp: Path, result, rig, logs, design, build: str):
    """The path a rig owner takes after identify: RIG.toml and RIG_tuning.toml
    as the command writes them, the rig's current design as the tune's first
    trial (``budget.start = "scenario"``), the tune on TUNE_TRIALS trials and
    TUNE_SAMPLES plant samples; the best design's [controller] and the tune's summary."""
    import tomllib
    import heli_cosim
    from heli_cosim.errors import CosimError
    from heli_cosim.validation import read_toml
    from heli_cosim.identify.report import write_outputs
    from heli_cosim.scenario import resolve_scenario_path
    from heli_cosim.tomlwrite import dumps
    template = read_toml(resolve_scenario_path("quanser_2dof"), "scenario")
    tuning_template = read_toml(resolve_scenario_path("quanser_2dof", "tuning"), "tuning")
    (tmp / "id").mkdir()
    written = write_outputs(tmp / "id" / "rig.toml", result, rig, template, tuning_template, logs, {})
    scenario = tomllib.loads(written["scenario"].read_text(encoding="utf-8"))
    scenario["controller"].update(design)  # the rig's current design, on the identified nominal model
    written["scenario"].write_text(dumps(scenario), encoding="utf-8")
    tuning = tomllib.loads(written["tuning"].read_text(encoding="utf-8"))
    tuning["budget"].update(trials=TUNE_TRIALS, start="scenario")
    tuning["plants"]["samples"] = TUNE_SAMPLES
    written["tuning"].write_text(dumps(tuning), encoding="utf-8")
    summary = heli_cosim.tune(written["tuning"], tmp / "tune", build_dir=build, workers=1)
    if not (tmp / "tune" / "best.toml").is_file():
        import csv
        with open(tmp / "tune" / "trials.csv", newline="") as fh:
            first = next(csv.DictReader(fh), {})
        raise CosimError(f"no trial of the tune ran to the end (its first: {first.get('reason', '?')})")
    best = tomllib.loads((tmp / "tune" / "best.toml").read_text(encoding="utf-8"))
    return best["controller"], summary


def run_case(case, build: str):
    """One case, end to end; a dict of what was measured (or why it could not be)."""
    from heli_cosim.build import nominal_table1
    from heli_cosim.errors import HeliCosimError, InputError
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.identify.excite import experiment, nominal_of
    from heli_cosim.identify.fit import FitOptions, identify
    from heli_cosim.identify.logs import LogFormat, read_logs
    from heli_cosim.identify.model import Rig
    from heli_cosim.results import run_to_folder
    from heli_cosim.scenario import derive, parse_scenario
    label, plant, sensors, lag, noise, design = case
    counts = (4096, 8192) if sensors == "rig" else (0, 0)
    quanser = _quanser()
    t1 = nominal_table1()
    # The case's current design: Quanser's tuned one on the Quanser-type rigs, the FMUs' defaults on Table 1's.
    controller = dict(quanser["controller"]) if design == "quanser" else {}
    design_keys = {k: v for k, v in controller.items() if not k.endswith("_nom")}
    # The design tuned on the wrong rig, with that rig's nominal model: the FMUs' defaults (tuned on
    # Table 1's rig-like plant, Table 1 as the nominal model) on the Quanser-type rigs, Quanser's on Table 1's.
    wrong = {} if design == "quanser" else dict(quanser["controller"])
    rig_plant = {**plant, "encoder_counts_pitch": counts[0], "encoder_counts_yaw": counts[1], "noise_std": noise,
                 "noise_seed": 7, "rate_filter_cutoff": 125.0 if sensors == "rig" else 0.0,
                 "thrust_time_constant": lag, "pitch_stops": 1, "pitch_min": -0.65, "pitch_max": 0.65}
    rig_data = {"plant": rig_plant, "controller": controller}
    row = {"plant": label, "sensors": sensors, "lag_ms": 1000 * lag, "noise": noise, "truth": dict(plant),
           "hold_share": hold_share(plant)}
    from heli_cosim.build import ensure_built
    paths = ensure_built(Path(build), fmi=2, notice=lambda text: None)
    with tempfile.TemporaryDirectory() as tmp, FmuSet(paths, 2) as fmus:
        tmp = Path(tmp)
        data, _ = experiment(rig_data, nominal_of(rig_data, t1), duration=60.0, name="study")
        rec = run_to_folder(fmus, parse_scenario(data, "<study>", tmp), tmp / "exp", plot=False)
        row["experiment"] = rec.verdict.kind
        if not rec.result.complete:
            row["error"] = f"experiment {rec.verdict.text}"
            return row
        rig = Rig(24.0, -0.65, 0.65, counts[0], counts[1], noise)
        t0 = time.perf_counter()
        try:
            logs = read_logs([tmp / "exp"], LogFormat(), rig)
            result = identify(logs, rig, {n: plant[n] for n in FIXED}, FitOptions())
        except InputError as exc:
            row["error"] = "refused: " + "; ".join(exc.problems)[:200]
            return row
        row["time_s"] = time.perf_counter() - t0
        row["evaluations"], row["timings"] = result.nfev, result.timings
        truth = {**plant, "thrust_time_constant": lag}
        row["error_pct"] = {n: 100 * (result.estimate[n] / truth[n] - 1) for n in ESTIMATED}
        row["lag_error_ms"] = 1000 * (result.estimate["thrust_time_constant"] - lag)
        row["covered"] = {n: bool(result.interval[n][0] <= truth[n] <= result.interval[n][1])
                          for n in ESTIMATED + ("thrust_time_constant",)}
        row["fit_validation"] = min(min(f.values()) for f in result.fit_validation.values())
        row["fit_estimation"] = min(min(f.values()) for f in result.fit_estimation.values())
        t0 = time.perf_counter()
        try:
            tuned, tune_summary = _tuned_design(tmp, result, rig, [log.name for log in logs], design_keys, build)
        except HeliCosimError as exc:
            row["error"] = f"tune failed: {exc}"[:200]
            return row
        row["tune_s"], row["tune_best"] = time.perf_counter() - t0, tune_summary["best"]["score"]
        row["tracking"] = {}
        for which, ctrl in (("identified", tuned), ("wrong rig", wrong)):
            base = {**json.loads(json.dumps(quanser)), "controller": ctrl}  # the design and its nominal model
            sc = derive(base, name="study_tracking", where="<study>", base_dir=ROOT / "scenarios",
                        plant=rig_plant, simulation={"stop_time": 30.0, "settle_time": 10.0})
            try:
                tr = run_to_folder(fmus, sc, tmp / which.replace(" ", "_"), plot=False)
            except HeliCosimError as exc:
                row["tracking"][which] = {"verdict": "failed", "text": f"failed: {exc}"[:80]}
                continue
            m = tr.metrics
            row["tracking"][which] = {
                "verdict": tr.verdict.kind, "text": tr.verdict.text.split(";")[0],
                "rms_deg": math.degrees(max(m["pitch"]["rms_error"], m["yaw"]["rms_error"])),
                "saturated_pct": 100 * max(m["pitch"]["saturated_fraction"], m["yaw"]["saturated_fraction"])}
    return row


def _fmt_row(r) -> str:
    head = f"| {r['plant']} | {r['sensors']} | {r['lag_ms']:.0f} | {1e4 * r['noise']:.1f} |"
    if "error" in r:
        return head + f" {r['error']} |" + " |" * 6
    err = " ".join(f"{r['error_pct'][n]:+.2f}" for n in ESTIMATED)
    cover = sum(r["covered"].values())
    track = "; ".join(f"{v['verdict']} {v.get('rms_deg', float('nan')):.3f} deg {v.get('saturated_pct', float('nan')):.1f} %"
                      for v in r["tracking"].values())
    return (head + f" {err} | {r['lag_error_ms']:+.2f} | {cover}/{len(r['covered'])} | {r['fit_validation']:.2f} | "
            f"{r['time_s']:.0f} ({r.get('evaluations', '?')}) | {r['tune_s']:.0f} ({r['tune_best']:.2f}) | {track} |")


def _within(tracking) -> bool:
    """The rig targets: steady RMS error at most 0.2 deg and at most 2 % of the samples saturated, on both axes."""
    return tracking.get("rms_deg", math.inf) <= 0.2 and tracking.get("saturated_pct", math.inf) <= 2.0


def _key(case_or_row):
    """What makes a case: its plant (every parameter), sensors, noise and lag; a row of another seed or
    another --random does not match."""
    if isinstance(case_or_row, dict):
        r = case_or_row
        return (r["plant"], r["sensors"], round(r["lag_ms"]), f"{r['noise']:.12g}",
                tuple(f"{r['truth'][n]:.12g}" for n in NAMES))
    label, plant, sensors, lag, noise, _ = case_or_row
    return label, sensors, round(1000 * lag), f"{noise:.12g}", tuple(f"{plant[n]:.12g}" for n in NAMES)


def table(rows, spec: str) -> str:
    ok = [r for r in rows if "error" not in r]
    lines = [f"Cases: {spec}. {len(ok)} of {len(rows)} identified and tuned.", "",
             "| plant | sensors | lag [ms] | noise [1e-4 rad] | error [%] of " + ", ".join(ESTIMATED) +
             " | lag error [ms] | truth in 95 % interval | validation fit [%] (worst axis) | identification [s] "
             "(evaluations) | tune [s] (best score) | tracking of the paper's references on the true plant: the design "
             "tuned on the identified model; the design tuned on the wrong rig |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [_fmt_row(r) for r in rows]
    if ok:
        worst = {n: max(abs(r["error_pct"][n]) for r in ok) for n in ESTIMATED}
        worst_rig = {n: max([abs(r["error_pct"][n]) for r in ok if r["sensors"] == "rig"] or [float("nan")])
                     for n in ESTIMATED}
        worst_ideal = {n: max([abs(r["error_pct"][n]) for r in ok if r["sensors"] == "ideal"] or [float("nan")])
                       for n in ESTIMATED}
        covered = sum(sum(r["covered"].values()) for r in ok)
        total = sum(len(r["covered"]) for r in ok)
        lines += ["", "Summary:", "",
                  "- worst estimate error, rig sensors [%]: " + ", ".join(f"{n} {v:.2f}" for n, v in worst_rig.items()),
                  "- worst estimate error, ideal sensors [%]: " + ", ".join(f"{n} {v:.2f}" for n, v in worst_ideal.items()),
                  f"- worst lag error: {max(abs(r['lag_error_ms']) for r in ok):.2f} ms",
                  f"- coverage of the 95 % intervals: {covered} of {total} ({100 * covered / total:.1f} %)",
                  f"- worst validation fit: {min(r['fit_validation'] for r in ok):.2f} %",
                  f"- identification time: median {np.median([r['time_s'] for r in ok]):.0f} s, "
                  f"worst {max(r['time_s'] for r in ok):.0f} s (2 shared cores, the cases run "
                  f"side by side)",
                  f"- tune: median {np.median([r['tune_s'] for r in ok]):.0f} s; best score below 1 (every "
                  f"target met on every run of the tune) in {sum(r['tune_best'] < 1 for r in ok)} of {len(ok)}",
                  "- tracking (verdict of the paper's references, 30 s, on the true plant): " +
                  ", ".join(f"the design tuned on the {which.replace('identified', 'identified model')} tracks in "
                            f"{sum(r['tracking'].get(which, {}).get('verdict') == 'tracks' for r in ok)} of {len(ok)}"
                            for which in ("identified", "wrong rig")) +
                  "; within 0.2 deg and 2 % saturated: " +
                  ", ".join(f"{which} {sum(_within(r['tracking'].get(which, {})) for r in ok)} of {len(ok)}"
                            for which in ("identified", "wrong rig"))]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reduced", action="store_true",
                    help="Table 1 and Quanser at three lags with rig sensors and at 30 ms with ideal ones, each random "
                         "plant at one lag with rig sensors (11 cases with 3 random plants) instead of 72")
    ap.add_argument("--random", type=int, default=None,
                    help="random plants within +-50 %% of the Quanser rig (default: 3 reduced, 10 full)")
    ap.add_argument("--seed", type=int, default=24)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--build-dir", default=str(ROOT / "build"))
    ap.add_argument("--docs", default=str(ROOT / "docs" / "identification.md"))
    ap.add_argument("--json", help="also write the rows as JSON, after each case")
    ap.add_argument("--resume", action="store_true", help="keep the cases already in --json, run the rest")
    ap.add_argument("--only", help="run these cases only (indices into the case list, e.g. 0,4); no docs written")
    ap.add_argument("--no-run", action="store_true",
                    help="run nothing: the table of the cases --json holds (the first line says how many of all)")
    args = ap.parse_args()
    from heli_cosim.build import ensure_built
    ensure_built(Path(args.build_dir), fmi=2)
    n_random = args.random if args.random is not None else (3 if args.reduced else 10)
    every, redrawn = cases(args.reduced, n_random, args.seed)
    from heli_cosim.fileio import write_text
    done = {}
    if args.resume and args.json and Path(args.json).is_file():
        done = {_key(r): r for r in json.loads(Path(args.json).read_text())}
    todo = [c for c in every if _key(c) not in done]
    if args.only:
        todo = [every[int(i)] for i in args.only.split(",")]
    if args.no_run:
        todo = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_case, todo, [args.build_dir] * len(todo)):
            print(_fmt_row(row), flush=True)
            done[_key(row)] = row
            if args.json:
                write_text(Path(args.json), json.dumps([done[_key(c)] for c in every if _key(c) in done], indent=1,
                                                       default=float))
    rows = [done[_key(c)] for c in (todo if args.only else every) if _key(c) in done]
    spec = ("reduced: Table 1 and the Quanser rig with rig sensors at lags 0, 30 and 100 ms and with ideal sensors at "
            f"30 ms; {n_random} random plants (within +-50 % of the Quanser rig) with rig sensors, one lag each "
            "(0, 30, 100 ms in turn)"
            if args.reduced else f"Table 1, the Quanser rig and {n_random} random plants (within +-50 % of the "
            f"Quanser rig), each with rig sensors and ideal ones, at lags 0, 30 and 100 ms")
    spec += (f" ({redrawn} draws redrawn whose pitch motor needs more than {100 * HOLD_SHARE:.0f} % of V_max to hold "
             f"the pitch level); rig sensors: encoders 4096 / 8192 counts, noise uniform in 1-3e-4 rad; "
             f"seed {args.seed}"
             + (f"; {time.perf_counter() - t0:.0f} s with {args.workers} worker(s)" if todo else "")
             + (f" for the {len(todo)} cases run this time" if 0 < len(todo) < len(every) else "")
             + (f"; the table holds {len(rows)} of the {len(every)} cases" if len(rows) < len(every) else ""))
    text = table(rows, spec)
    print(text)
    if args.only:
        return
    docs = Path(args.docs)
    template = docs.read_text(encoding="utf-8") if docs.is_file() else ""
    begin, end = "<!-- study: begin (tools/identification_study.py) -->", "<!-- study: end -->"
    if begin in template and end in template:
        text = template.split(begin)[0] + begin + "\n" + text + "\n" + end + template.split(end, 1)[1]
    else:
        text = template + f"\n{begin}\n{text}\n{end}\n"
    write_text(docs, text)
    print(f"wrote {docs}")


if __name__ == "__main__":
    main()
