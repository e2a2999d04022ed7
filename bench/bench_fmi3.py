"""FMI 2.0 against FMI 3.0, side by side in one process, printed (never asserted):

1. the per-call cost of the three raw calls a
master's hot loop makes per instance (``FmuInstance.fast_calls()``: set the
inputs from a ctypes array, one step, get the outputs into a ctypes array;
each returns the status, which is checked here as the master checks it), for
the controller (10 in, 10 out) and the plant (4 in, 4 out), measured side by
side in one process, printed (never asserted).  fmpy's own wrappers of the
same FMI functions (two Python frames more, and a status check raising
FMICallException) are measured beside them for reference.

Each block times ``--calls`` calls in a row; a figure is the least block mean
over ``--blocks`` blocks (the cost without interference from other
processes; the median is printed beside it).  The versions alternate block
by block, so both see the same machine load.

2. one controller step as the master makes it (set 10, doStep, get 10 through
   ``fast_calls()``), fed the inputs of a closed-loop run, for the FMI 3.0
   twin against a do-nothing pythonfmu3 FMU with the same interface (the
   floor, ``bench/floor_fmu3``), and the same pair in FMI 2.0 (``bench/floor_fmu``),
   the four interleaved in blocks of ``--steps`` / 10: medians and 99th
   percentiles, ratios of medians;
3. the 40 s paper case 2 run end to end through the master (recording every
   10 ms) on the FMI 3.0 twins against the FMI 2.0 FMUs, ``--runs`` runs of
   each, alternating: medians, ratio.

    python bench/bench_fmi3.py [--calls 1000] [--blocks 40] [--steps 20000] [--runs 5]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import sys
import tempfile
import time
from ctypes import c_double, c_uint
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_core import build_floor, closed_loop_inputs  # noqa: E402
from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.master import Master  # noqa: E402
from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS  # noqa: E402
from heli_cosim.scenario import load_scenario, on_fmi_version  # noqa: E402

H = 1e-3
INPUTS = {"HeliController": [0.1, 0.2, 0.3, -0.1, 0.15, 0.25, 0.0, 0.0, 0.0, 0.0],
          "HeliPlant": [5.0, 6.0, 0.0, 0.0]}
PORTS = {"HeliController": (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS), "HeliPlant": (PLANT_INPUTS, PLANT_OUTPUTS)}


class Bench:
    """One initialised instance with its fast calls, fmpy's wrapped calls and buffers."""

    def __init__(self, file: FmuFile):
        self.inst = inst = file.instantiate("bench")
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        ins, outs = PORTS[file.model_identifier]
        self.n_in, self.n_out = len(ins), len(outs)
        self.vr_in, self.vr_out = (c_uint * self.n_in)(*file.vr(ins)), (c_uint * self.n_out)(*file.vr(outs))
        self.buf_in = (c_double * self.n_in)(*INPUTS[file.model_identifier])
        self.buf_out = (c_double * self.n_out)()
        self.fast = inst.fast_calls()[:3]
        f, c = inst.fmu, inst.fmu.component
        if file.fmi_version == 2:
            self.wrapped = (functools.partial(f.fmi2SetReal, c), functools.partial(f.fmi2DoStep, c),
                            functools.partial(f.fmi2GetReal, c))
        else:
            from ctypes import byref
            from fmpy.fmi3 import fmi3Boolean, fmi3Float64
            flags, last = [fmi3Boolean() for _ in range(3)], fmi3Float64()
            refs = [byref(x) for x in flags] + [byref(last)]
            self.wrapped = (lambda vr, n, v: f.fmi3SetFloat64(c, vr, n, v, n),
                            lambda t, h, no_set_prior: f.fmi3DoStep(c, t, h, no_set_prior, *refs),
                            lambda vr, n, v: f.fmi3GetFloat64(c, vr, n, v, n))
        self.steps = 0

    def time_calls(self, which: str, what: str, calls: int) -> float:
        """Mean wall time of one call [s] over ``calls`` calls."""
        set_reals, do_step, get_reals = self.fast if which == "fast" else self.wrapped
        vr_in, vr_out, buf_in, buf_out, n_in, n_out = (self.vr_in, self.vr_out, self.buf_in, self.buf_out,
                                                       self.n_in, self.n_out)
        clock, bad = time.perf_counter, 1  # a status above Warning fails, as in the master
        if what == "set":
            t0 = clock()
            for _ in range(calls):
                if set_reals(vr_in, n_in, buf_in) > bad:
                    raise RuntimeError("set failed")
            return (clock() - t0) / calls
        if what == "get":
            t0 = clock()
            for _ in range(calls):
                if get_reals(vr_out, n_out, buf_out) > bad:
                    raise RuntimeError("get failed")
            return (clock() - t0) / calls
        k = self.steps
        if what == "step":
            t0 = clock()
            for i in range(k, k + calls):
                if do_step(i * H, H, 1) > bad:
                    raise RuntimeError("step failed")
            elapsed = clock() - t0
        else:  # the three together, as a master's loop makes them
            t0 = clock()
            for i in range(k, k + calls):
                if (set_reals(vr_in, n_in, buf_in) > bad or do_step(i * H, H, 1) > bad
                        or get_reals(vr_out, n_out, buf_out) > bad):
                    raise RuntimeError("a call failed")
            elapsed = clock() - t0
        self.steps = k + calls
        return elapsed / calls

    def free(self):
        self.inst.free()


def build_floor3(dest: Path) -> Path:
    """The do-nothing pythonfmu3 FMU of bench/floor_fmu3, built into ``dest``."""
    import subprocess
    src = ROOT / "bench" / "floor_fmu3" / "heli_floor_fmu3.py"
    shared = [ROOT / "fmu_src" / "controller" / "heli_controller_interface.py",
              ROOT / "fmu_src" / "controller" / "heli_nn_law.py", ROOT / "fmu_src" / "common" / "heli_fmu_common.py",
              ROOT / "fmu_src" / "common" / "heli_nominal.py"]
    subprocess.run([sys.executable, "-m", "pythonfmu3", "build", "-f", str(src), "-d", str(dest), *map(str, shared)],
                   check=True, capture_output=True,
                   env=dict(os.environ, PYTHONPATH=os.pathsep.join(
                       [str(ROOT / "fmu_src" / "controller"), str(ROOT / "fmu_src" / "common")])))
    return dest / "HeliFloor.fmu"


class Stepper:
    """One initialised controller-like instance (either version) stepped as the
    master steps it: set 10 inputs, doStep, get 10 outputs, through
    ``fast_calls()``; the time runs on from block to block."""

    def __init__(self, file: FmuFile, inputs: np.ndarray):
        self.inst = inst = file.instantiate("bench")
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        self.calls = inst.fast_calls()[:3]
        self.vr_in = (c_uint * 10)(*file.vr(CONTROLLER_INPUTS))
        self.vr_out = (c_uint * 10)(*file.vr(CONTROLLER_OUTPUTS))
        self.buf_in, self.buf_out = (c_double * 10)(), (c_double * 10)()
        self.inputs = inputs
        self.k = 0

    def latencies(self, steps: int) -> np.ndarray:
        """Per-step wall time [s] of the next ``steps`` steps."""
        set_reals, do_step, get_reals = self.calls
        vr_in, vr_out, buf_in, buf_out, inputs = self.vr_in, self.vr_out, self.buf_in, self.buf_out, self.inputs
        out = np.empty(steps)
        clock = time.perf_counter
        for j in range(steps):
            k = self.k + j
            buf_in[:] = inputs[k % len(inputs)]
            t0 = clock()
            if set_reals(vr_in, 10, buf_in) > 1 or do_step(k * H, H, 1) > 1 or get_reals(vr_out, 10, buf_out) > 1:
                raise RuntimeError(f"{self.inst.name}: a call failed: {self.inst.last_messages()}")
            out[j] = clock() - t0
        self.k += steps
        return out

    def free(self):
        self.inst.free()


def bench_steps_both(paths2, paths3, floor2: Path, floor3: Path, steps: int, blocks: int = 10):
    """Per-step latencies [s] of the controller and the floor of each version,
    ``{("controller" | "floor", version): array}``, the four interleaved in
    ``blocks`` blocks, fed the controller inputs of a closed-loop run."""
    inputs = closed_loop_inputs(paths2["HeliController"], paths2["HeliPlant"])
    files = {("controller", 2): FmuFile(paths2["HeliController"]), ("floor", 2): FmuFile(floor2),
             ("controller", 3): FmuFile(paths3["HeliController"], fmi_version=3),
             ("floor", 3): FmuFile(floor3, fmi_version=3)}
    steppers = {key: Stepper(f, inputs) for key, f in files.items()}
    try:
        out = {key: [] for key in files}
        for _ in range(blocks):
            for key, stepper in steppers.items():
                out[key].append(stepper.latencies(max(1, steps // blocks)))
        return {key: np.concatenate(v) for key, v in out.items()}
    finally:
        for stepper in steppers.values():
            stepper.free()
        for f in files.values():
            f.close()


def bench_runs_both(paths2, paths3, runs: int):
    """Wall times [s] of paper case 2 (40 s at 1 kHz) end to end through the
    master, ``{2: [...], 3: [...]}``, the versions alternating run by run."""
    base = load_scenario(ROOT / "scenarios" / "paper_case2.toml")
    files = {2: (FmuFile(paths2["HeliController"]), FmuFile(paths2["HeliPlant"])),
             3: (FmuFile(paths3["HeliController"], fmi_version=3), FmuFile(paths3["HeliPlant"], fmi_version=3))}
    masters = {v: Master(*pair) for v, pair in files.items()}
    walls = {2: [], 3: []}
    try:
        for _ in range(runs):
            for v, master in masters.items():
                scenario = on_fmi_version(base, v)
                started = time.perf_counter()
                r = master.run(scenario)
                walls[v].append(time.perf_counter() - started)
                assert r.complete, r.error
    finally:
        for master in masters.values():
            master.close()
        for pair in files.values():
            for f in pair:
                f.close()
    return walls


def fmt(seconds: float) -> str:
    return f"{seconds * 1e9:.0f} ns" if seconds < 1e-5 else f"{seconds * 1e6:.1f} us"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=1000, help="calls per block (default: %(default)s)")
    ap.add_argument("--blocks", type=int, default=40, help="blocks per figure (default: %(default)s)")
    ap.add_argument("--steps", type=int, default=20000, help="controller steps of each of the four FMUs "
                                                             "(default: %(default)s)")
    ap.add_argument("--runs", type=int, default=5, help="40 s runs of each version (default: %(default)s)")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths2 = build_all(Path(tmp), fmi="both")
        build = Path(tmp)
        paths3 = {n: build / "fmi3" / p.name for n, p in paths2.items()}
        floors = {2: build_floor(build / "floor2"), 3: build_floor3(build / "floor3")}
        steps = bench_steps_both(paths2, paths3, floors[2], floors[3], args.steps)
        walls = bench_runs_both(paths2, paths3, args.runs)
        for name in ("HeliController", "HeliPlant"):
            with FmuFile(build / f"{name}.fmu", name) as f2, \
                    FmuFile(build / "fmi3" / f"{name}.fmu", name, fmi_version=3) as f3:
                benches = {2: Bench(f2), 3: Bench(f3)}
                try:
                    n_in, n_out = benches[2].n_in, benches[2].n_out
                    for which in ("fast", "wrapped"):
                        for what, label in (("set", f"set {n_in}"), ("step", "doStep"), ("get", f"get {n_out}"),
                                            ("all", f"set {n_in} + doStep + get {n_out}")):
                            times = {2: [], 3: []}
                            for _ in range(args.blocks):
                                for v in (2, 3):
                                    times[v].append(benches[v].time_calls(which, what, args.calls))
                            best = {v: min(times[v]) for v in (2, 3)}
                            med = {v: statistics.median(times[v]) for v in (2, 3)}
                            rows.append((name, "fast_calls()" if which == "fast" else "fmpy's wrappers", label,
                                         f"{fmt(best[2])} ({fmt(med[2])})", f"{fmt(best[3])} ({fmt(med[3])})",
                                         f"{best[3] / best[2]:.2f}"))
                finally:
                    for b in benches.values():
                        b.free()
    print(f"# FMI 2.0 vs FMI 3.0 per-call cost ({platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; least "
          f"(median) block mean of {args.blocks} blocks of {args.calls} calls)\n")
    print("| FMU | calls | call | FMI 2.0 | FMI 3.0 | ratio 3.0 / 2.0 (least) |\n|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    print(step_table(steps, args.steps))
    print()
    print(run_table(walls))
    # end as heli-cosim does: pythonfmu's export libraries may corrupt the heap at exit (README)
    sys.stdout.flush()
    os._exit(0)


def us(x: float) -> str:
    return f"{x * 1e6:.1f} µs"


def step_rows(steps):
    """(figure, median, p99 / note) rows of :func:`bench_steps_both`'s latencies."""
    med = {k: float(np.median(v)) for k, v in steps.items()}
    p99 = {k: float(np.percentile(v, 99)) for k, v in steps.items()}
    return [("FMI 3.0 controller step (set 10, doStep, get 10; fast_calls)", us(med["controller", 3]),
             us(p99["controller", 3])),
            ("do-nothing pythonfmu3 floor, same calls", us(med["floor", 3]), us(p99["floor", 3])),
            ("ratio FMI 3.0 controller / pythonfmu3 floor (medians)",
             f"{med['controller', 3] / med['floor', 3]:.2f}", ""),
            ("FMI 2.0 controller step, same calls, same blocks", us(med["controller", 2]), us(p99["controller", 2])),
            ("do-nothing pythonfmu floor, same calls", us(med["floor", 2]), us(p99["floor", 2])),
            ("ratio FMI 2.0 controller / pythonfmu floor (medians)",
             f"{med['controller', 2] / med['floor', 2]:.2f}", ""),
            ("ratio FMI 3.0 / FMI 2.0 controller step (medians)",
             f"{med['controller', 3] / med['controller', 2]:.2f}",
             f"floors: {med['floor', 3] / med['floor', 2]:.2f}")]


def run_rows(walls):
    """(figure, median, note) rows of :func:`bench_runs_both`'s wall times."""
    med = {v: statistics.median(w) for v, w in walls.items()}
    n = len(walls[2])
    return [(f"paper case 2, 40 s at 1 kHz, our master, FMI 3.0 twins (median of {n}, alternating)",
             f"{med[3]:.3f} s", f"x{40.0 / med[3]:.1f} real time"),
            (f"the same on the FMI 2.0 FMUs (median of {n})", f"{med[2]:.3f} s", f"x{40.0 / med[2]:.1f} real time"),
            ("ratio FMI 3.0 / FMI 2.0 40 s run (medians)", f"{med[3] / med[2]:.2f}",
             f"least: {min(walls[3]) / min(walls[2]):.2f}")]


def step_table(steps, n_steps) -> str:
    head = f"# One controller step, FMI 3.0 and FMI 2.0 against their do-nothing floors ({n_steps} steps each)\n\n"
    return head + "| figure | median | p99 / note |\n|---|---|---|\n" + "\n".join(
        f"| {a} | {b} | {c} |" for a, b, c in step_rows(steps))


def run_table(walls) -> str:
    head = "# Paper case 2 end to end, FMI 3.0 against FMI 2.0\n\n"
    return head + "| figure | median | note |\n|---|---|---|\n" + "\n".join(
        f"| {a} | {b} | {c} |" for a, b, c in run_rows(walls))


if __name__ == "__main__":
    main()
