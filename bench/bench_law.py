"""The NN controller's cost, measured side by side in one process (printed, never asserted):

1. one controller step through fmpy (set 10 inputs, doStep, get 10 outputs)
   against the same calls on the do-nothing pythonfmu floor FMU with the same
   interface, and, with ``--against REV``, against the controller built from
   git revision REV: every FMU stepped in interleaved blocks, ``--reps``
   times, so all see the same machine load; the ratio is taken per
   repetition and its median printed;
2. the law alone (``AdaptiveNNLaw.step`` under timeit) of this tree and of
   REV, interleaved, with the NN and the observer on and off: the
   differences say what the scalar part, the observer and the NN cost;
3. where the NN part of this tree's law goes: each numpy or struct call of
   its hot path timed alone on the law's own arrays.

    python bench/bench_law.py [--against REV] [--reps 9] [--steps 3000]

Two controllers in one process must not share module names (every
pythonfmu FMU shares one ``sys.modules``), so REV's modules are renamed
with a suffix before pythonfmu builds them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from ctypes import c_double, c_uint
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_core import build_floor  # noqa: E402
from heli_cosim.build import build_controller  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS  # noqa: E402

FMU_DIRS = ("fmu_src/controller", "fmu_src/common")
MODES = (("NN + observer", {}), ("observer only", {"use_nn": False}),
         ("neither", {"use_nn": False, "use_observer": False}))


def sources_at(rev: str, dest: Path) -> str:
    """Write the controller's Python sources at git revision ``rev`` into
    ``dest``, every module renamed ``<name>_rev``; returns that suffix."""
    suffix = "_rev"
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "-r", "--name-only", rev, "--", *FMU_DIRS],
                            check=True, capture_output=True, text=True).stdout.split()
    modules = sorted({Path(f).stem for f in listed if f.endswith(".py")}, key=len, reverse=True)
    rename = re.compile(r"\b(" + "|".join(map(re.escape, modules)) + r")\b")
    dest.mkdir(parents=True, exist_ok=True)
    for f in listed:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{f}"], check=True, capture_output=True,
                              text=True).stdout
        name = Path(f).name
        if name.endswith(".py"):
            text = rename.sub(lambda m: m.group(1) + suffix, text)
            name = Path(f).stem + suffix + ".py"
        (dest / name).write_text(text, encoding="utf-8")
    return suffix


def build_controller_at(src: Path, suffix: str, dest: Path) -> Path:
    """pythonfmu-build the renamed controller sources in ``src`` into ``dest``."""
    script = src / f"heli_controller_fmu{suffix}.py"
    others = [p for p in sorted(src.iterdir()) if p != script]
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(dest),
                    "--handle-state", "--serialize-state", *map(str, others)],
                   check=True, capture_output=True, env=dict(os.environ, PYTHONPATH=str(src)))
    return dest / "HeliController.fmu"


class Stepper:
    """One live instance of an FMU, stepped in timed blocks at 1 kHz."""

    def __init__(self, file: FmuFile, inputs: np.ndarray):
        self.inst = file.instantiate("bench")
        self.inst.call("setupExperiment", startTime=0.0)
        self.inst.call("enterInitializationMode")
        self.inst.call("exitInitializationMode")
        self.vr_in = (c_uint * len(CONTROLLER_INPUTS))(*file.vr(CONTROLLER_INPUTS))
        self.vr_out = (c_uint * len(CONTROLLER_OUTPUTS))(*file.vr(CONTROLLER_OUTPUTS))
        self.inputs = inputs
        self.k = 0

    def block(self, steps: int) -> float:
        """Median wall time [s] of ``steps`` steps of set 10 inputs + doStep + get 10 outputs."""
        f, c = self.inst.fmu, self.inst.fmu.component
        vr_in, vr_out = self.vr_in, self.vr_out
        n_in, n_out = len(vr_in), len(vr_out)
        buf_in, buf_out = (c_double * n_in)(), (c_double * n_out)()
        inputs, n_rows = self.inputs, len(self.inputs)
        out = np.empty(steps)
        clock = time.perf_counter
        for i in range(steps):
            k = self.k + i
            buf_in[:] = inputs[k % n_rows]
            t0 = clock()
            f.fmi2SetReal(c, vr_in, n_in, buf_in)
            status = f.fmi2DoStep(c, k * 1e-3, 1e-3, 1)
            f.fmi2GetReal(c, vr_out, n_out, buf_out)
            out[i] = clock() - t0
            if status != 0:
                raise RuntimeError(f"doStep returned {status} at step {k}")
        self.k += steps
        return float(np.median(out))

    def free(self):
        self.inst.free()


def bench_fmus(paths: dict, steps: int, reps: int) -> dict:
    """Per FMU, the median step time [s] of each repetition (interleaved blocks,
    the order rotated every repetition)."""
    rng = np.random.default_rng(0)
    inputs = rng.normal(0, 0.2, (1000, len(CONTROLLER_INPUTS))).tolist()
    files = {name: FmuFile(path) for name, path in paths.items()}
    steppers = {name: Stepper(f, inputs) for name, f in files.items()}
    try:
        for s in steppers.values():
            s.block(500)  # warm-up: imports, first allocations
        medians = {name: [] for name in paths}
        names = list(paths)
        for r in range(reps):
            for name in names[r % len(names):] + names[:r % len(names)]:
                medians[name].append(steppers[name].block(steps))
        return medians
    finally:
        for s in steppers.values():
            s.free()
        for f in files.values():
            f.close()


def law_timer(module, inputs, **changes):
    """A function running the law over ``inputs`` once (1000 steps of 1 ms)."""
    law = module.AdaptiveNNLaw(module.LawParameters(**changes))
    step = law.step
    for x in inputs:
        step(*x, 1e-3)

    def run():
        for x in inputs:
            step(*x, 1e-3)
    return run


def bench_laws(modules: dict, reps: int) -> dict:
    """{(law, mode): median µs per step}, every law and mode interleaved."""
    rng = np.random.default_rng(0)
    inputs = [tuple(r) for r in rng.normal(0, 0.2, (1000, 10)).tolist()]
    timers = {(name, mode): law_timer(mod, inputs, **changes)
              for name, mod in modules.items() for mode, changes in MODES}
    times = {key: [] for key in timers}
    for _ in range(reps):
        for key, run in timers.items():
            times[key].append(timeit.timeit(run, number=2) / 2000 * 1e6)
    return {key: statistics.median(v) for key, v in times.items()}


def nn_breakdown(module, reps: int) -> list:
    """(piece, ns) for every call of the NN part of ``step``, on the law's own
    arrays (it mirrors ``AdaptiveNNLaw.step``: keep the two in step)."""
    law = module.AdaptiveNNLaw(module.LawParameters())
    rng = np.random.default_rng(0)
    for x in rng.normal(0, 0.2, (40, 10)).tolist():
        law.step(*x, 1e-3)
    basis_matrix, features, left, right, slots = law._nn_arrays
    a, b, c, d, e, f, g, h, i, j = rng.normal(0, 0.2, 10).tolist()
    exponent = np.dot(basis_matrix, features)
    basis = np.exp(exponent, out=slots[0])
    products = np.dot(basis, left)
    pair = np.dot(products, right)
    pack, pack_pair = module._PACK_FEATURES, module._PACK_PAIR
    pieces = [
        ("features [X, X*X, 1]: 10 squares + one struct.pack_into",
         lambda: pack(features, 0, a, b, c, d, e, f, g, h, i, j,
                      a * a, b * b, c * c, d * d, e * e, f * f, g * g, h * h, i * i, j * j)),
        (f"exponents: np.dot(basis_matrix {basis_matrix.shape[0]}x{basis_matrix.shape[1]}, features)",
         lambda: np.dot(basis_matrix, features)),
        ("H = np.exp(exponents, out=column of L)", lambda: np.exp(exponent, out=slots[0])),
        (f"L^T H: np.dot(H, L {left.shape[0]}x{left.shape[1]})", lambda: np.dot(basis, left)),
        (f"R^T (L^T H): np.dot(., R {right.shape[0]}x{right.shape[1]})", lambda: np.dot(products, right)),
        ("two floats out: .tolist()", lambda: pair.tolist()),
        ("(35): one row of R, struct.pack_into", lambda: pack_pair(right, 32, a, b)),
        (f"fold every {module._PENDING} steps (per step)", None),
    ]
    out = []
    for label, fn in pieces:
        if fn is None:
            saved = law.get_state()
            n = 2000
            t = min(timeit.repeat(law._fold, number=n, repeat=reps)) / n / module._PENDING
            law.set_state(saved)
        else:
            n = 20000
            t = min(timeit.repeat(fn, number=n, repeat=reps)) / n
        out.append((label, t * 1e9))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", metavar="REV", help="also build and time the controller of this git revision")
    ap.add_argument("--reps", type=int, default=9, help="interleaved repetitions (default 9)")
    ap.add_argument("--steps", type=int, default=3000, help="steps per FMU per repetition (default 3000)")
    args = ap.parse_args(argv)
    sys.path[:0] = [str(ROOT / d) for d in FMU_DIRS]
    modules = {"this tree": importlib.import_module("heli_nn_law")}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = {"floor": build_floor(tmp / "floor"), "this tree": build_controller(tmp / "tree")}
        if args.against:
            rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.against], check=True,
                                 capture_output=True, text=True).stdout.strip()
            suffix = sources_at(args.against, tmp / "rev_src")
            paths[rev] = build_controller_at(tmp / "rev_src", suffix, tmp / "rev")
            sys.path.insert(0, str(tmp / "rev_src"))
            modules[rev] = importlib.import_module("heli_nn_law" + suffix)
        fmu_times = bench_fmus(paths, args.steps, args.reps)
        law_times = bench_laws(modules, max(5, args.reps))
        pieces = nn_breakdown(modules["this tree"], 5)

    floor = fmu_times["floor"]
    print(f"# NN controller cost ({platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}; {args.reps} interleaved repetitions of {args.steps} steps)\n")
    print("| FMU step (set 10, doStep, get 10) | median | range of the repetitions' medians | ratio to the floor "
          "(median, range) |\n|---|---|---|---|")
    for name, t in fmu_times.items():
        ratios = [a / b for a, b in zip(t, floor)]
        ratio = "" if name == "floor" else f"{statistics.median(ratios):.3f} ({min(ratios):.3f} to {max(ratios):.3f})"
        print(f"| {name} | {statistics.median(t) * 1e6:.2f} µs | {min(t) * 1e6:.2f} to {max(t) * 1e6:.2f} µs "
              f"| {ratio} |")
    print("\n| law alone, µs per step (median) | " + " | ".join(modules) + " |\n|---|"
          + "---|" * len(modules))
    for mode, _ in MODES:
        print(f"| {mode} | " + " | ".join(f"{law_times[(name, mode)]:.2f}" for name in modules) + " |")
    for label, a, b in (("scalar part: (29), (6)-(7), (9), (34), u = P^T v, (8)", "neither", None),
                        ("observer (18)-(19)", "observer only", "neither"),
                        ("NN: (13), (15), W^T H, (35)", "NN + observer", "observer only")):
        print(f"| {label} | " + " | ".join(
            f"{law_times[(name, a)] - (law_times[(name, b)] if b else 0.0):.2f}" for name in modules) + " |")
    print("\n| NN part of this tree's law, each call alone | ns (best of 5) |\n|---|---|")
    for label, ns in pieces:
        print(f"| {label} | {ns:.0f} |")
    print(f"| sum | {sum(ns for _, ns in pieces):.0f} |")


if __name__ == "__main__":
    main()
