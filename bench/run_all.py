"""All benchmarks, printed as a Markdown table and written to bench/results.md.

    python bench/run_all.py            # about two minutes on 2 cores

Every comparison is a ratio of figures measured side by side in this run
(the machine is shared and noisy); latencies are given as median and 99th
percentile.

1. controller step through fmpy (set 10 inputs, doStep, get 10 outputs),
   20 000 steps, against the same calls on a do-nothing pythonfmu FMU with
   the same interface (the floor), interleaved in blocks;
2. plant step (one 1 ms communication step) through fmpy;
3. paper case 2, 40 s at 1 kHz, through our master (recording every 10 ms):
   wall time, real-time factor, and the share of the time spent in each FMU
   and in the master, measured inside one run (timers around every FMI call
   of the loop: the three add up to that run's wall time);
4. the same system run by libcosim and by Ecos from our exported .ssp:
   ratios ours / libcosim and ours / Ecos;
6. tune throughput with 1 and 2 dask workers (trials per second, the share of
   the workers' time spent outside trials, the speed-up);
5. sweep throughput with 1 and 2 dask workers (40 s runs of case 2), the
   per-run overhead of the sweep machinery (scheduling, transfer, writing:
   worker-seconds per run against the run's own wall time on its worker),
   and the run's setup (parse, fmi2Reset, initialisation, metrics) against
   its stepping loop;
7. the FMI 3.0 twins (bench/bench_fmi3.py): the controller step against a
   do-nothing pythonfmu3 floor, beside the FMI 2.0 pair in the same
   interleaved blocks (the master's calls, ``fast_calls()``), and the 40 s
   paper case 2 run on the FMI 3.0 twins against the FMI 2.0 FMUs,
   alternating run by run: ratios of medians.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_core import bench_run, bench_shares, bench_steps, build_floor  # noqa: E402
from bench_fmi3 import bench_runs_both, bench_steps_both, build_floor3, run_rows, step_rows  # noqa: E402
from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.scenario import load_scenario  # noqa: E402


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def us(x: float) -> str:
    return f"{x * 1e6:.1f} µs"


def bench_libcosim(paths, tmp, runs):
    from heli_cosim.ssp import export_ssp
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    ssp = export_ssp(load_scenario(ROOT / "scenarios" / "paper_case2.toml"), paths, Path(tmp) / "case2.ssp")
    walls = []
    for _ in range(runs):
        started = time.perf_counter()
        ex = CosimExecution.from_ssp_file(str(ssp))
        assert ex.simulate_until(40 * 10 ** 9)
        walls.append(time.perf_counter() - started)
        del ex
    return walls


def bench_ecos(paths, tmp, runs):
    """Wall times [s] of the exported paper case 2 run by Ecos (step by step to 40 s)."""
    from ecospy import EcosSimulation
    from heli_cosim.ssp import PARAMETER_SET, export_ssp
    ssp = export_ssp(load_scenario(ROOT / "scenarios" / "paper_case2.toml"), paths, Path(tmp) / "case2_ecos.ssp")
    walls = []
    import os
    previous = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = str(tmp)  # Ecos leaves its extracted SSP (ecos_ssp_<uuid>) in $TMPDIR
    try:
        for _ in range(runs):
            started = time.perf_counter()
            sim = EcosSimulation(step_size=1e-3, ssp_path=str(ssp))
            sim.init(parameter_set=PARAMETER_SET)
            sim.step_until(40.0)
            sim.terminate()
            walls.append(time.perf_counter() - started)
            del sim
    finally:
        if previous is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = previous
    return walls


def bench_tune(paths, tmp, n_trials):
    """Tune throughput with 1 and 2 workers: trials of 2 plants x 20 s of the
    paper's references; the machinery's share of a trial is the worker time
    not spent inside trials (Optuna, the shared study, scheduling)."""
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.tune import load_tune, plant_overrides, run_tune
    (Path(tmp) / "refs.toml").write_text((ROOT / "scenarios" / "paper_references.toml").read_text())
    (Path(tmp) / "tune.toml").write_text(
        'name = "bench"\nscenarios = ["refs.toml"]\nstop_time = 20.0\nsettle_time = 10.0\n'
        # a neighbourhood of the defaults in which every design finishes: trials of full length
        '[plants]\nsamples = 1\nseed = 1\n[parameters]\ngamma = { low = 0.0015, high = 0.0025, log = true }\n'
        'F = { low = 45.0, high = 60.0, keys = ["F_pitch", "F_yaw"] }\n'
        f'[budget]\ntrials = {n_trials}\nseed = 1\n')
    spec = load_tune(Path(tmp) / "tune.toml")
    with FmuSet(paths) as fmus:
        plants = plant_overrides(spec, fmus.file("HeliPlant"))
    out = {}
    for round_, workers in enumerate((1, 2, 1, 2)):
        folder = Path(tmp) / f"tune{round_}"
        summary = run_tune(spec, plants, paths, folder, workers=workers, progress=False)
        table = list(__import__("csv").DictReader(open(folder / "trials.csv")))
        inside = sum(float(r["seconds"]) for r in table if r["seconds"])
        wall = summary["execution_wall_time_s"]
        out.setdefault(workers, []).append({"trials_per_s": len(table) / wall,
                                            "machinery": 1 - inside / (wall * workers),
                                            "ok": sum(r["status"] == "ok" for r in table) / len(table)})
    return {w: {k: statistics.median(x[k] for x in v) for k in v[0]} for w, v in out.items()}


def bench_sweep(paths, tmp, n_runs):
    from heli_cosim.sweep import expand, load_sweep, run_sweep
    (Path(tmp) / "base.toml").write_text((ROOT / "scenarios" / "paper_case2.toml").read_text())
    (Path(tmp) / "sweep.toml").write_text(
        f'base = "base.toml"\n[monte_carlo]\nsamples = {n_runs}\nseed = 3\n'
        '[monte_carlo.parameters."plant.Ma"]\ndistribution = "uniform"\nrelative = true\nlow = -0.2\nhigh = 0.2\n')
    samples = {1: [], 2: []}
    with FmuFile(paths["HeliController"]) as cf, FmuFile(paths["HeliPlant"]) as pf:
        runs = expand(load_sweep(Path(tmp) / "sweep.toml"), {"plant": pf, "controller": cf})
    # 1 and 2 workers alternately, twice: both see the same machine load.
    for round_, workers in enumerate((1, 2, 1, 2)):
        folder = Path(tmp) / f"sweep{round_}"
        summary = run_sweep(load_sweep(Path(tmp) / "sweep.toml"), runs, paths, folder, workers=workers,
                            progress=False)
        table = list(__import__("csv").DictReader(open(folder / "runs.csv")))
        sim = statistics.mean(float(r["sim_wall_time_s"]) for r in table)  # stepping loop
        own = statistics.mean(float(r["wall_time_s"]) for r in table)  # the whole run on its worker
        per_run = summary["execution_wall_time_s"] * workers / n_runs  # worker-seconds per run
        samples[workers].append({"runs_per_s": n_runs / summary["execution_wall_time_s"],
                                 "machinery": per_run / own - 1,  # scheduling, transfer, writing
                                 "setup": own / sim - 1})  # scenario parse, reset, init, metrics
    return {w: {k: statistics.median(x[k] for x in v) for k in v[0]} for w, v in samples.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sweep-runs", type=int, default=12)
    ap.add_argument("--tune-trials", type=int, default=16)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results.md"))
    args = ap.parse_args(argv)
    started = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_all(Path(tmp) / "build")  # both versions: the FMI 3.0 twins in build/fmi3
        paths3 = {n: Path(tmp) / "build" / "fmi3" / p.name for n, p in paths.items()}
        floor_path = build_floor(Path(tmp))
        ctrl, floor, plant = bench_steps(paths, floor_path, args.steps)
        rows += [("controller step (set 10, doStep, get 10)", us(np.median(ctrl)), us(np.percentile(ctrl, 99)), "≤ 100 µs p99"),
                 ("do-nothing pythonfmu floor, same calls", us(np.median(floor)), us(np.percentile(floor, 99)), ""),
                 ("ratio controller / floor (medians)", f"{np.median(ctrl) / np.median(floor):.2f}", "", "≤ 1.5"),
                 ("plant step, 1 ms (set 4, doStep, get 4)", us(np.median(plant)), us(np.percentile(plant, 99)), "≤ 5 µs median")]
        walls = bench_run(paths, args.runs)
        wall = statistics.median(walls)
        timed_wall, c_time, p_time = bench_shares(paths)
        rows += [(f"paper case 2, 40 s at 1 kHz, our master (median of {args.runs})", f"{wall:.3f} s",
                  f"x{40.0 / wall:.1f} real time", "≤ 1 s (x40)"),
                 ("  share: controller FMU / plant FMU / master (one timed run)",
                  f"{100 * c_time / timed_wall:.0f} % / {100 * p_time / timed_wall:.0f} % / "
                  f"{100 * (1 - (c_time + p_time) / timed_wall):.0f} %",
                  f"timed run {timed_wall:.3f} s ({100 * (timed_wall / wall - 1):+.0f} % for the timers)", "")]
        fmi3_steps = bench_steps_both(paths, paths3, floor_path, build_floor3(Path(tmp) / "floor3"), args.steps)
        rows += [(a, b, c, "") for a, b, c in step_rows(fmi3_steps)]
        rows += [(a, b, c, "") for a, b, c in run_rows(bench_runs_both(paths, paths3, args.runs))]
        lc = bench_libcosim(paths, tmp, max(1, args.runs // 2))
        lc_wall = statistics.median(lc)
        rows += [(f"same system from the exported .ssp, libcosim (median of {len(lc)})", f"{lc_wall:.3f} s",
                  f"x{40.0 / lc_wall:.1f} real time", ""),
                 ("ratio ours / libcosim (wall)", f"{wall / lc_wall:.2f}", "", "≤ 0.5")]
        ec = bench_ecos(paths, tmp, max(1, args.runs // 2))
        ec_wall = statistics.median(ec)
        rows += [(f"same system from the exported .ssp, Ecos (median of {len(ec)})", f"{ec_wall:.3f} s",
                  f"x{40.0 / ec_wall:.1f} real time", ""),
                 ("ratio ours / Ecos (wall)", f"{wall / ec_wall:.2f}", "", "")]
        sw = bench_sweep(paths, tmp, args.sweep_runs)
        for w in (1, 2):
            rows.append((f"sweep, {args.sweep_runs} runs of 40 s case 2, {w} worker{'s' * (w > 1)} (median of 2)",
                         f"{sw[w]['runs_per_s']:.3f} runs/s",
                         f"machinery {100 * sw[w]['machinery']:.1f} % of a run; run setup "
                         f"{100 * sw[w]['setup']:.1f} % of its stepping", "≤ 10 %" if w == 1 else ""))
        rows += [
                 ("speed-up 2 workers / 1 worker", f"{sw[2]['runs_per_s'] / sw[1]['runs_per_s']:.2f}", "", "≥ 1.7")]
        tu = bench_tune(paths, tmp, args.tune_trials)
        for w in (1, 2):
            rows.append((f"tune, {args.tune_trials} trials of 2 plants x 20 s, {w} worker{'s' * (w > 1)} (median of 2)",
                         f"{tu[w]['trials_per_s']:.3f} trials/s",
                         f"machinery {100 * tu[w]['machinery']:.1f} % of the workers' time; "
                         f"{100 * tu[w]['ok']:.0f} % of the trials ran to the end", "≤ 10 %"))
        rows.append(("tune speed-up 2 workers / 1 worker", f"{tu[2]['trials_per_s'] / tu[1]['trials_per_s']:.2f}",
                     "", "≥ 1.7"))
    total = time.perf_counter() - started
    header = (f"# heli-cosim benchmarks\n\n{cpu_name()}, {__import__('os').cpu_count()} cores, "
              f"Python {platform.python_version()}, numpy {np.__version__}; `python bench/run_all.py` "
              f"took {total:.0f} s.\n\n| figure | median | p99 / note | target |\n|---|---|---|---|\n")
    table = header + "\n".join(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows) + "\n"
    print(table)
    Path(args.out).write_text(table)
    # end as heli-cosim does: pythonfmu's export libraries may corrupt the heap at exit (README)
    sys.stdout.flush()
    __import__("os")._exit(0)


if __name__ == "__main__":
    main()
