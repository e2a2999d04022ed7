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


def cases(reduced: bool, n_random: int, seed: int):
    """(label, plant parameters, sensors, lag, which design) of every case."""
    from heli_cosim.build import nominal_table1
    t1 = {n: nominal_table1()[n] for n in NAMES}
    q = {n: float(_quanser()["plant"][n]) for n in NAMES}
    rng = np.random.default_rng(seed)
    randoms = [{n: q[n] * rng.uniform(0.5, 1.5) for n in NAMES} for _ in range(n_random)]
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
    return out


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
    controller = dict(quanser["controller"]) if design == "quanser" else {}
    wrong = ({f"{n}_nom": t1[n] for n in NAMES} if design == "quanser"
             else {f"{n}_nom": float(quanser["plant"][n]) for n in NAMES})
    rig_plant = {**plant, "encoder_counts_pitch": counts[0], "encoder_counts_yaw": counts[1], "noise_std": noise,
                 "noise_seed": 7, "rate_filter_cutoff": 125.0 if sensors == "rig" else 0.0,
                 "thrust_time_constant": lag, "pitch_stops": 1, "pitch_min": -0.65, "pitch_max": 0.65}
    rig_data = {"plant": rig_plant, "controller": controller}
    row = {"plant": label, "sensors": sensors, "lag_ms": 1000 * lag, "noise": noise}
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
            result = identify(logs, rig, {n: plant[n] for n in FIXED}, FitOptions(), keep_traces=False)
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
        identified = {f"{n}_nom": result.estimate[n] for n in NAMES}
        row["tracking"] = {}
        base = json.loads(json.dumps(quanser))
        base["controller"] = controller  # the case's design: Quanser's tuned one, or the FMUs' defaults
        for which, nominal in (("identified", identified), ("wrong rig", wrong)):
            sc = derive(base, name="study_tracking", where="<study>", base_dir=ROOT / "scenarios",
                        plant=rig_plant, controller=nominal, simulation={"stop_time": 30.0, "settle_time": 10.0})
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
        return head + f" {r['error']} |" + " |" * 7
    err = " ".join(f"{r['error_pct'][n]:+.2f}" for n in ESTIMATED)
    cover = sum(r["covered"].values())
    track = "; ".join(f"{v['verdict']} {v.get('rms_deg', float('nan')):.3f} deg {v.get('saturated_pct', float('nan')):.1f} %"
                      for v in r["tracking"].values())
    return (head + f" {err} | {r['lag_error_ms']:+.2f} | {cover}/{len(r['covered'])} | {r['fit_validation']:.2f} | "
            f"{r['time_s']:.0f} ({r.get('evaluations', '?')}) | {track} |")


def table(rows, spec: str) -> str:
    ok = [r for r in rows if "error" not in r]
    lines = [f"Cases: {spec}. {len(ok)} of {len(rows)} identified.", "",
             "| plant | sensors | lag [ms] | noise [1e-4 rad] | error [%] of " + ", ".join(ESTIMATED) +
             " | lag error [ms] | truth in 95 % interval | validation fit [%] (worst axis) | time [s] (evaluations) | "
             "tracking of the paper's references on the true plant: nominal model identified; from the wrong rig |",
             "|---|---|---|---|---|---|---|---|---|---|"]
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
                  f"- coverage of the 95 % intervals: {covered} of {total} ({100 * covered / total:.0f} %)",
                  f"- worst validation fit: {min(r['fit_validation'] for r in ok):.2f} %",
                  f"- identification time: median {np.median([r['time_s'] for r in ok]):.0f} s, "
                  f"worst {max(r['time_s'] for r in ok):.0f} s (2 shared cores, the cases run "
                  f"side by side)",
                  "- tracking (verdict of the paper's references, 30 s, on the true plant): " +
                  ", ".join(f"{which} nominal model tracks in "
                            f"{sum(r['tracking'].get(which, {}).get('verdict') == 'tracks' for r in ok)} of {len(ok)}"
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
    ap.add_argument("--json", help="also write the rows as JSON")
    args = ap.parse_args()
    from heli_cosim.build import ensure_built
    ensure_built(Path(args.build_dir), fmi=2)
    n_random = args.random if args.random is not None else (3 if args.reduced else 10)
    todo = cases(args.reduced, n_random, args.seed)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = []
        for row in pool.map(run_case, todo, [args.build_dir] * len(todo)):
            print(_fmt_row(row), flush=True)
            rows.append(row)
    spec = ("reduced: Table 1 and the Quanser rig with rig sensors at lags 0, 30 and 100 ms and with ideal sensors at "
            f"30 ms; {n_random} random plants (within +-50 % of the Quanser rig) with rig sensors, one lag each "
            "(0, 30, 100 ms in turn)"
            if args.reduced else f"Table 1, the Quanser rig and {n_random} random plants (within +-50 % of the "
            f"Quanser rig), each with rig sensors and ideal ones, at lags 0, 30 and 100 ms")
    spec += (f"; rig sensors: encoders 4096 / 8192 counts, noise uniform in 1-3e-4 rad; seed {args.seed}; "
             f"{time.perf_counter() - t0:.0f} s with {args.workers} worker(s)")
    text = table(rows, spec)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    from heli_cosim.fileio import write_text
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
