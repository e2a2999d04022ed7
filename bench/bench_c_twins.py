"""The C twins against the Python twins, side by side in one run (printed, never asserted):

1. one controller step through fmpy (set 10 inputs, doStep, get 10 outputs) of
   each controller FMU, fed a closed-loop run's inputs, and one step of the C
   plant (set 4, doStep 1 ms, get 4), interleaved in blocks so that all see the
   same machine load: medians, and each controller against the plant;
2. the C controllers' doStep in the bare C host (tests/native_host/twin_host.c,
   closed loop with the C plant, no Python in the process): median and worst
   of 10^6 steps at the default 32 nodes;
3. the 40 s paper run (paper_references, 1 kHz) through the master with each
   twin, the same process and plant: wall-time medians and the ratio;
4. a sweep of 100 runs (2 workers) and a 50-trial tune (1 worker: with two,
   the sampler sees the trials' results in the order they end, which timing decides)
   on each twin, the same files and plants: wall times, the ratio, and how far
   apart their results are;
5. back to back: every shipped scenario on both twins of its controller, both
   FMI versions, the largest |difference| of any recorded value [SI units].

    python bench/bench_c_twins.py [--steps 20000] [--runs 5] [--host-steps 1000000] [--no-studies]
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_core import closed_loop_inputs, step_latencies  # noqa: E402
from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.fmuset import FmuSet  # noqa: E402
from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS  # noqa: E402
from heli_cosim.names import C_TWINS, FMU_NAMES  # noqa: E402
from heli_cosim.scenario import derive, load_scenario  # noqa: E402

CONTROLLERS = ("HeliController", "HeliControllerC", "HeliLQRI", "HeliLQRIC")
SWEEP_ROW = "sweep of 100 runs (robustness_rig, 2 workers)"
TUNE_ROW = "tune of 50 trials (bench/studies/tune_bench.toml, 1 worker)"
PLANT_IO = (["Vp", "Vy", "d_pitch", "d_yaw"], ["theta", "phi", "theta_dot", "phi_dot"])


def bench_fmpy_steps(paths, steps: int, blocks: int = 10):
    """Per-step latencies [s] of every controller and of the plant, interleaved in blocks."""
    inputs = closed_loop_inputs(paths["HeliController"], paths["HeliPlant"])
    plant_inputs = np.random.default_rng(0).normal(5, 1, (1000, 4))
    files = {n: FmuFile(paths[n]) for n in (*CONTROLLERS, "HeliPlant")}
    out = {n: [] for n in files}
    block = max(1, steps // blocks)
    try:
        for _ in range(blocks):
            for n in CONTROLLERS:
                out[n].append(step_latencies(files[n], block, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, inputs))
            out["HeliPlant"].append(step_latencies(files["HeliPlant"], block, *PLANT_IO, plant_inputs))
    finally:
        for f in files.values():
            f.close()
    return {n: np.concatenate(v) for n, v in out.items()}


def bench_host(paths, steps: int, folder: Path):
    """The C controllers' doStep in the bare closed-loop C host: {name: (median ns, worst ns, allocs)}."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return {}
    import fmpy
    host = folder / "twin_host"
    subprocess.run([cc, "-std=c99", "-D_GNU_SOURCE", "-O2", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                    str(ROOT / "tests" / "native_host" / "twin_host.c"), "-o", str(host), "-ldl", "-lm",
                    "-lpthread"], check=True)
    figures = {}
    with FmuFile(paths["HeliPlant"]) as plant:
        for name in C_TWINS.values():
            with FmuFile(paths[name]) as ctrl:
                vrs = lambda f, names: ",".join(str(f.variables[n].valueReference) for n in names)  # noqa: E731
                proc = subprocess.run(
                    [str(host), str(ctrl.binary), ctrl.model_description.guid, str(plant.binary),
                     plant.model_description.guid, str(steps), "0.001", "-ci", vrs(ctrl, CONTROLLER_INPUTS),
                     "-co", vrs(ctrl, ["Vp", "Vy"]), "-pi", vrs(plant, PLANT_IO[0]), "-po", vrs(plant, PLANT_IO[1]),
                     "-every", str(steps), "-stats"], capture_output=True, text=True, check=True)
            words = proc.stdout.splitlines()[-1].split()
            stats = dict(zip(words[::2], words[1::2]))
            figures[name] = (float(stats["median_ns"]), float(stats["max_ns"]), int(stats["allocs"]))
    return figures


def bench_runs(paths, runs: int):
    """Wall times [s] of the 40 s paper run on each twin of the NN controller, alternating."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_references.toml")
    walls = {"HeliController": [], "HeliControllerC": []}
    with FmuSet({n: paths[n] for n in FMU_NAMES}) as fmus:
        for name in walls:  # instances made before timing
            fmus.master(name).run(derive(scenario, controller_fmu=name, simulation={"stop_time": 12.0}))
        for _ in range(runs):
            for name in walls:
                s = derive(scenario, controller_fmu=name)
                started = time.perf_counter()
                r = fmus.master(name).run(s)
                walls[name].append(time.perf_counter() - started)
                assert r.complete, r.error
    return walls


def _cli(*args) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], check=True, cwd=ROOT,
                   capture_output=True, text=True)
    return time.perf_counter() - started


def _metric_columns(rows):
    return [k for k in rows[0] if k.endswith(("_rms_error", "_max_abs_error", "_saturated_fraction", "_chatter"))]


def _trials(folder: Path) -> list:
    """A tune's trials.csv rows."""
    with open(folder / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _compare_tunes(a: Path, b: Path, parameters) -> dict:
    """How far two tunes of one file agree: the trials whose parameters are the same (to the bit),
    and among those the ones whose scores agree to 1e-9 (relative)."""
    ra, rb = _trials(a), _trials(b)
    same = [(x, y) for x, y in zip(ra, rb) if all(x[p] == y[p] for p in parameters)]
    close = [x for x, y in same if x["score"] and y["score"]
             and abs(float(x["score"]) - float(y["score"])) <= 1e-9 * max(1.0, abs(float(x["score"])))]
    worst = max(same, key=lambda xy: abs(float(xy[0]["score"] or 0) - float(xy[1]["score"] or 0)), default=None)
    return {"trials": len(ra), "same_parameters": len(same), "same_scores": len(close),
            "worst": None if worst is None else (worst[0]["trial"], worst[0]["score"], worst[1]["score"],
                                                  worst[0]["saturated_pct"])}


def bench_studies(build_dir: Path, folder: Path):
    """A 100-run sweep and a 50-trial tune on each twin: {study: {impl: wall [s]}}, and their results' gap."""
    out = {}
    sweep = ROOT / "scenarios" / "sweeps" / "robustness_rig.toml"
    rows = {}
    sweep_name, tune_name = SWEEP_ROW, TUNE_ROW
    out[sweep_name] = {}
    for impl in ("python", "c"):
        target = folder / f"sweep_{impl}"
        out[sweep_name][impl] = _cli("sweep", sweep, "--impl", impl, "--out", target, "--quiet", "--build-dir",
                                     build_dir)
        with open(target / "runs.csv", newline="") as fh:
            rows[impl] = sorted(csv.DictReader(fh), key=lambda r: int(r["index"]))
    cols = _metric_columns(rows["python"])
    gap = max(abs(float(a[c]) - float(b[c])) for a, b in zip(rows["python"], rows["c"]) for c in cols
              if a[c] and b[c])
    out["sweep gap"] = gap
    tune = ROOT / "bench" / "studies" / "tune_bench.toml"
    out[tune_name] = {}
    best = {}
    for impl in ("python", "c"):
        target = folder / f"tune_{impl}"
        out[tune_name][impl] = _cli(
            "tune", tune, "--impl", impl, "--trials", 50, "--workers", 1, "--out", target, "--quiet", "--build-dir",
            build_dir)
        best[impl] = json.loads((target / "summary.json").read_text())
    out["tune best"] = {impl: (best[impl]["best"] or {}).get("score") for impl in best}
    out["tune agreement"] = _compare_tunes(folder / "tune_python", folder / "tune_c",
                                           ("k1", "k2", "F", "gamma", "Gamma_w", "sigma_1"))
    return out


def back_to_back(build_dir: Path):
    """{(scenario, pair, FMI version): (max |difference| [SI], the column it is in)} over every shipped scenario."""
    from heli_cosim.build import version_dir
    from heli_cosim.names import twin_of
    out = {}
    for version in (2, 3):
        folder = version_dir(build_dir, version)
        with FmuSet({n: folder / f"{n}.fmu" for n in FMU_NAMES}, version) as fmus:
            for path in sorted((ROOT / "scenarios").glob("*.toml")):
                scenario = load_scenario(path)
                runs = [fmus.master(twin_of(scenario.controller_fmu, impl)).run(
                    derive(scenario, controller_fmu=twin_of(scenario.controller_fmu, impl),
                           simulation={"fmi_version": version})).data for impl in ("python", "c")]
                diff, column = max((float(np.max(np.abs(runs[0][n] - runs[1][n]))), n) for n in runs[0].dtype.names)
                pair = f"{twin_of(scenario.controller_fmu, 'python')} / {twin_of(scenario.controller_fmu, 'c')}"
                out[(path.stem, pair, version)] = (diff, column)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--host-steps", type=int, default=1_000_000)
    ap.add_argument("--no-studies", action="store_true", help="skip the sweep and the tune (minutes)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        build_dir = Path(tmp) / "build"
        paths = build_all(build_dir, fmi="both")
        steps = bench_fmpy_steps(paths, args.steps)
        host = bench_host(paths, args.host_steps, Path(tmp))
        walls = bench_runs(paths, args.runs)
        studies = None if args.no_studies else bench_studies(build_dir, Path(tmp))
        b2b = back_to_back(build_dir)
    print(f"# C twins against Python twins ({platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"median of {args.steps} steps / {args.runs} runs)\n")
    plant = float(np.median(steps["HeliPlant"]))
    print("| one step through fmpy | median | p99 | against the C plant's step |\n|---|---|---|---|")
    for name in (*CONTROLLERS, "HeliPlant"):
        med, p99 = float(np.median(steps[name])), float(np.percentile(steps[name], 99))
        print(f"| {name} | {med * 1e6:.2f} us | {p99 * 1e6:.2f} us | {med / plant:.2f}x |")
    if host:
        print(f"\n| doStep in the bare C host ({args.host_steps} steps, closed loop) | median | worst | heap calls |"
              "\n|---|---|---|---|")
        for name, (med, worst, allocs) in host.items():
            print(f"| {name} | {med:.0f} ns | {worst / 1e3:.0f} us | {allocs} |")
    py, c = statistics.median(walls["HeliController"]), statistics.median(walls["HeliControllerC"])
    print("\n| 40 s paper run (paper_references) | wall median | ratio |\n|---|---|---|")
    print(f"| HeliController (Python) | {py:.3f} s | 1.00 |")
    print(f"| HeliControllerC (C) | {c:.3f} s | {py / c:.2f}x faster |")
    if studies:
        print("\n| study (local workers) | python | c | ratio |\n|---|---|---|---|")
        for name in (SWEEP_ROW, TUNE_ROW):
            p, q = studies[name]["python"], studies[name]["c"]
            print(f"| {name} | {p:.1f} s | {q:.1f} s | {p / q:.2f}x faster |")
        print(f"\nThe sweep's metrics on the two twins differ by at most {studies['sweep gap']:.3g} (their units); "
              f"the tune's best objective: python {studies['tune best']['python']!r}, c {studies['tune best']['c']!r}.")
        agree = studies["tune agreement"]
        trial, a, b, sat = agree["worst"] or ("-", "", "", "")
        print(f"The two tunes drew the same parameters in {agree['same_parameters']} of {agree['trials']} trials; "
              f"their scores agree to 1e-9 in {agree['same_scores']}; the largest gap is trial {trial} "
              f"({a} against {b}, saturated {sat} % of the time).")
    print("\n| scenario | twins | FMI 2.0: max abs difference | FMI 3.0 | in |\n|---|---|---|---|---|")
    for name, pair in sorted({(k[0], k[1]) for k in b2b}):
        d2, c2 = b2b[(name, pair, 2)]
        d3, _ = b2b[(name, pair, 3)]
        print(f"| {name} | {pair} | {d2:.2g} | {d3:.2g} | {c2 if d2 else '(bit-identical)'} |")


if __name__ == "__main__":
    main()
