"""FMI 2.0 against FMI 3.0: the per-call cost of the three raw calls a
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

    python bench/bench_fmi3.py [--calls 1000] [--blocks 40]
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.names import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS  # noqa: E402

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


def fmt(seconds: float) -> str:
    return f"{seconds * 1e9:.0f} ns" if seconds < 1e-5 else f"{seconds * 1e6:.1f} us"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=1000, help="calls per block (default: %(default)s)")
    ap.add_argument("--blocks", type=int, default=40, help="blocks per figure (default: %(default)s)")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        build_all(Path(tmp), fmi="both")
        build = Path(tmp)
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
    # end as heli-cosim does: pythonfmu's export libraries may corrupt the heap at exit (README)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
