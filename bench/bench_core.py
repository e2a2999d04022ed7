"""Core speed figures, printed (never asserted):

1. one controller step through fmpy (set 10 inputs, doStep, get 10 outputs),
   fed the inputs of a closed-loop run, against the same calls on a
   do-nothing pythonfmu FMU with the same interface, measured side by side in
   this process (interleaved blocks): ratio of medians;
2. one plant step through fmpy (set 4 inputs, doStep 1 ms, get 4 outputs);
3. the 40 s paper case 2 run end to end through the master (recording every
   10 ms): wall time and real-time factor, median of several runs.

    python bench/bench_core.py [--steps 20000] [--runs 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from ctypes import c_double, c_uint
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, Master  # noqa: E402
from heli_cosim.scenario import load_scenario  # noqa: E402


def build_floor(dest: Path) -> Path:
    src = ROOT / "bench" / "floor_fmu" / "heli_floor_fmu.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(dest),
                    str(ROOT / "fmu_src" / "controller" / "heli_controller_interface.py"),
                    str(ROOT / "fmu_src" / "controller" / "heli_nn_law.py"),
                    str(ROOT / "fmu_src" / "common" / "heli_fmu_common.py"),
                    str(ROOT / "fmu_src" / "common" / "heli_nominal.py")],
                   check=True, capture_output=True,
                   env=dict(os.environ, PYTHONPATH=os.pathsep.join(
                       [str(ROOT / "fmu_src" / "controller"), str(ROOT / "fmu_src" / "common")])))
    return dest / "HeliFloor.fmu"


def closed_loop_inputs(controller: Path, plant: Path) -> list:
    """The ten controller inputs at every step of ``scenarios/paper_references.toml``
    (40 s at 1 kHz, every parameter at its default) run through the real FMUs:
    what the controller sees in a run.  Random inputs would not do: they drive
    the observer and u to 1e5, where the NN's basis underflows."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_references.toml")
    scenario = dataclasses.replace(scenario, output_interval=scenario.step_size)
    with FmuFile(controller) as cf, FmuFile(plant) as pf, Master(cf, pf) as master:
        r = master.run(scenario)
        assert r.complete, r.error
    return np.column_stack([r.data[name] for name in CONTROLLER_INPUTS])


def step_latencies(file: FmuFile, steps: int, in_names, out_names, inputs: np.ndarray):
    """Per-step wall time [s] of set inputs + doStep + get outputs through fmpy."""
    inst = file.instantiate("bench")
    inst.call("setupExperiment", startTime=0.0)
    inst.call("enterInitializationMode")
    inst.call("exitInitializationMode")
    f, c = inst.fmu, inst.fmu.component
    vr_in = (c_uint * len(in_names))(*file.vr(in_names))
    vr_out = (c_uint * len(out_names))(*file.vr(out_names))
    buf_in = (c_double * len(in_names))()
    buf_out = (c_double * len(out_names))()
    n_in, n_out = len(in_names), len(out_names)
    out = np.empty(steps)
    clock = time.perf_counter
    for k in range(steps):
        buf_in[:] = inputs[k % len(inputs)]
        t0 = clock()
        f.fmi2SetReal(c, vr_in, n_in, buf_in)
        f.fmi2DoStep(c, k * 1e-3, 1e-3, 1)
        f.fmi2GetReal(c, vr_out, n_out, buf_out)
        out[k] = clock() - t0
    inst.free()
    return out


def fmt_us(x):
    return f"{x * 1e6:.1f} us"


def bench_steps(paths, floor_path, steps, blocks=10):
    """Per-step latencies [s]: controller and floor (interleaved in ``blocks``
    blocks so both see the same machine load), and the plant.  The controller
    sees the inputs of a closed-loop run (:func:`closed_loop_inputs`)."""
    rng = np.random.default_rng(0)
    ctrl_inputs = closed_loop_inputs(paths["HeliController"], paths["HeliPlant"])
    with FmuFile(paths["HeliController"]) as cf, FmuFile(floor_path) as ff, FmuFile(paths["HeliPlant"]) as pf:
        ctrl, floor = [], []
        block = max(1, steps // blocks)
        for _ in range(blocks):
            floor.append(step_latencies(ff, block, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, ctrl_inputs))
            ctrl.append(step_latencies(cf, block, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, ctrl_inputs))
        plant = step_latencies(pf, steps, ["Vp", "Vy", "d_pitch", "d_yaw"], ["theta", "phi", "theta_dot", "phi_dot"],
                               rng.normal(5, 1, (1000, 4)))
    return np.concatenate(ctrl), np.concatenate(floor), plant


def bench_run(paths, runs):
    """Wall times [s] of paper case 2 (40 s at 1 kHz) end to end through the master."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_case2.toml")
    walls = []
    with FmuFile(paths["HeliController"]) as cf, FmuFile(paths["HeliPlant"]) as pf, Master(cf, pf) as master:
        for _ in range(runs):
            started = time.perf_counter()
            r = master.run(scenario)
            walls.append(time.perf_counter() - started)
            assert r.complete, r.error
    return walls


def _timed(fn, total):
    """``fn`` with its own wall time added to ``total[0]`` [s] at every call."""
    clock = time.perf_counter

    def call(*args):
        t0 = clock()
        try:
            return fn(*args)
        finally:
            total[0] += clock() - t0
    return call


def bench_shares(paths):
    """Where one run of paper case 2 spends its time, measured inside that run:
    timers around every FMI call of the master's loop, so controller + plant +
    master add up to the run's wall time.  Returns (wall [s], controller [s],
    plant [s]); the timers' own cost lands in the master's part."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_case2.toml")
    with FmuFile(paths["HeliController"]) as cf, FmuFile(paths["HeliPlant"]) as pf, Master(cf, pf) as master:
        master.run(scenario)  # creates the instances; the timed run reuses them
        spent = {"controller": [0.0], "plant": [0.0]}
        for who, inst in (("controller", master.controller), ("plant", master.plant)):
            # The loop takes its FMI calls from fast_calls() at the start of a run: time those.
            calls = inst.fast_calls()
            timed = calls._replace(**{f: _timed(getattr(calls, f), spent[who])
                                      for f in ("set_reals", "do_step", "get_reals")})
            inst.fast_calls = lambda timed=timed: timed
        started = time.perf_counter()
        r = master.run(scenario)
        wall = time.perf_counter() - started
        assert r.complete, r.error
    return wall, spent["controller"][0], spent["plant"][0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_all(Path(tmp), fmi=2)
        ctrl, floor, plant = bench_steps(paths, build_floor(Path(tmp)), args.steps)
        wall = statistics.median(bench_run(paths, args.runs))
    rows = [("controller step (set 10, doStep, get 10)", fmt_us(np.median(ctrl)), fmt_us(np.percentile(ctrl, 99))),
            ("do-nothing pythonfmu floor, same calls", fmt_us(np.median(floor)), fmt_us(np.percentile(floor, 99))),
            ("ratio controller / floor (medians)", f"{np.median(ctrl) / np.median(floor):.2f}", ""),
            ("plant step, 1 ms (set 4, doStep, get 4)", fmt_us(np.median(plant)), fmt_us(np.percentile(plant, 99))),
            (f"paper case 2, 40 s at 1 kHz, median of {args.runs} runs", f"{wall:.3f} s wall",
             f"x{40.0 / wall:.1f} real time")]
    print(f"# heli-cosim core benchmark ({platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)\n")
    print("| figure | median | p99 / note |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")


if __name__ == "__main__":
    main()
