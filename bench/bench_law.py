"""The NN controller's cost, measured side by side in one process (printed, never asserted).

Everything is fed the controller inputs of a closed-loop run of
``scenarios/paper_references.toml`` (the real FMUs, every parameter at its
default, recorded at every step).

1. One controller step through fmpy (set 10 inputs, doStep, get 10 outputs)
   against the same calls on the do-nothing pythonfmu floor FMU with the same
   interface, on a controller whose law is a no-op (what the adapter,
   ``heli_fmu_common.ControllerSlave``, costs beyond the floor) and, with
   ``--against REV``, on the controller built from git revision REV.  Every
   FMU is stepped in interleaved blocks, ``--reps`` times, so that all see
   the same machine load; the ratio to the floor is taken per repetition and
   its median printed.
2. The law alone (``AdaptiveNNLaw.step`` under timeit, in process CPU time
   so that other processes on a shared machine count less) of this tree and
   of REV, interleaved, with the NN and the observer on and off: the
   differences say what the scalar part, the observer and the NN cost.
3. Where the NN part goes, in place: each piece (features, exponents, exp,
   W_hat^T H, the update of (35), the fold) cut out of a copy of the law, of
   this tree and of REV, and the copy timed with the others; and each numpy
   or struct call of this tree's hot path timed alone on the law's arrays.

    python bench/bench_law.py [--against REV] [--reps 9] [--steps 3000]

bench/law_results.md is the output of ``--against 7f8aa1b --reps 15``
(7f8aa1b: the law before its pieces were named).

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

from bench_core import build_floor, closed_loop_inputs  # noqa: E402
from heli_cosim.build import build_controller, build_plant  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS  # noqa: E402

FMU_DIRS = ("fmu_src/controller", "fmu_src/common")
MODES = (("NN + observer", {}), ("observer only", {"use_nn": False}),
         ("neither", {"use_nn": False, "use_observer": False}))

# In-place costs of the NN pieces: each piece is cut out of a copy of the law's
# source (the results of that copy are wrong, its time is what is left) and the
# difference to the whole law is the piece's cost, caches and all.  One
# (pattern, replacement) per form of the law: this tree's, and 7f8aa1b's
# (before the pieces were named).  A piece whose pattern matches nothing is n/a.
_ABLATED = "\n_ABLATED_EXPONENTS = -np.ones(32)\n_ABLATED_FEATURES = np.ones(21)\n_ABLATED_SCRATCH = np.empty(32)\n"
ABLATIONS = (
    ("features [X, X*X, 1]", (
        (r"_PACK_FEATURES\(features, 0,.*?u2p \* u2p\)", "pass"),
        (r"            x = \[theta, [^\n]*\]\n(.*?)np\.array\(x \+ \[v \* v for v in x\] \+ \[1\.0\]\)",
         r"\1_ABLATED_FEATURES"))),
    ("exponents: basis_matrix . features", (
        (r"np\.exp\(basis_matrix\.dot\(features, out=basis\), out=basis\)", "np.exp(_ABLATED_EXPONENTS, out=basis)"),
        (r"np\.exp\(np\.dot\(self\._basis_matrix, (np\.array\(x \+ \[v \* v for v in x\] \+ \[1\.0\]\))\),",
         r"np.exp((\1, _ABLATED_EXPONENTS)[1],"))),
    ("H = exp(exponents)", (
        (r"np\.exp\(basis_matrix\.dot\(features, out=basis\), out=basis\)",
         "basis_matrix.dot(features, out=_ABLATED_SCRATCH)"),
        (r"hvec = np\.exp\((np\.dot\(self\._basis_matrix, .*?\)\)),\s*out=self\._hcols\[pending\]\)",
         r"hvec = self._hcols[pending]; \1"))),
    ("W_hat^T H (two products, two floats out)", (
        (r"j1, j2 = basis\.dot\(left\)\.dot\(right\)\.tolist\(\)", "j1 = j2 = 0.0"),
        (r"j1, j2 = np\.dot\(np\.dot\(hvec, self\._g\), self\._j\)\.tolist\(\)", "j1 = j2 = 0.0"))),
    ("(35): the pending coefficient row", (
        (r"_PACK_PAIR\(right, \(2 \+ n\) \* _PAIR_BYTES, g \* z2p / f_p, g \* z2y / f_y\)", "pass"),
        (r"            row\[0\] = g \* z2p / f_p\n            row\[1\] = g \* z2y / f_y\n", ""))),
    ("(35): folding the pending terms", (
        (r"if n == _PENDING:\n                self\._fold\(\)\n            else:\n                self\._n_pending = n",
         "self._n_pending = 0 if n == _PENDING else n"),
        (r"if self\._pending == _PENDING:\n                self\._fold\(\)",
         "if self._pending == _PENDING:\n                self._pending = 0"))),
)


def ablated_laws(law_file: Path, dest: Path, tag: str) -> dict:
    """{piece: module} of copies of the law in ``law_file`` with that piece cut out."""
    source = law_file.read_text(encoding="utf-8")
    dest.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(dest))
    out = {}
    for k, (piece, forms) in enumerate(ABLATIONS):
        for pattern, replacement in forms:
            cut, n = re.subn(pattern, replacement, source, flags=re.S)
            if n == 1:
                name = f"heli_nn_law_{tag}_cut{k}"
                (dest / f"{name}.py").write_text(cut + _ABLATED, encoding="utf-8")
                out[piece] = importlib.import_module(name)
                break
    return out


def controller_sources(rev=None) -> dict:
    """{path: text} of the controller's Python sources and requirements, at git
    revision ``rev`` or, when None, as they are in this tree."""
    if rev is None:
        return {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8")
                for d in FMU_DIRS for p in sorted((ROOT / d).iterdir()) if p.suffix in (".py", ".txt")}
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "-r", "--name-only", rev, "--", *FMU_DIRS],
                            check=True, capture_output=True, text=True).stdout.split()
    return {f: subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{f}"], check=True, capture_output=True,
                              text=True).stdout for f in listed if f.endswith((".py", ".txt"))}


# Appended to a renamed copy of the law: the adapter and pythonfmu without the law.
NULL_LAW = """

_NULL_OUTPUT = LawOutput(*([0.0] * 10))
AdaptiveNNLaw.step = lambda self, *args: _NULL_OUTPUT
"""


def write_renamed(sources: dict, suffix: str, dest: Path, law_tail: str = "") -> None:
    """Write ``sources`` flat into ``dest``, every module renamed ``<name><suffix>``
    (two controllers in one process must not share a module name)."""
    modules = sorted({Path(f).stem for f in sources if f.endswith(".py")}, key=len, reverse=True)
    rename = re.compile(r"\b(" + "|".join(map(re.escape, modules)) + r")\b")
    dest.mkdir(parents=True, exist_ok=True)
    for f, text in sources.items():
        name = Path(f).name
        if name.endswith(".py"):
            text = rename.sub(lambda m: m.group(1) + suffix, text)
            if name == "heli_nn_law.py":
                text += law_tail
            name = Path(f).stem + suffix + ".py"
        (dest / name).write_text(text, encoding="utf-8")


def build_controller_at(src: Path, suffix: str, dest: Path) -> Path:
    """pythonfmu-build the renamed controller sources in ``src`` into ``dest``."""
    script = src / f"heli_controller_fmu{suffix}.py"
    others = [p for p in sorted(src.iterdir()) if p != script and p.suffix in (".py", ".txt")]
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


def bench_fmus(paths: dict, inputs: list, steps: int, reps: int) -> dict:
    """Per FMU, the median step time [s] of each repetition (interleaved blocks,
    the order rotated every repetition); every FMU steps through ``inputs``."""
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
    """A function running the law over the next 1000 rows of ``inputs`` (1 ms steps)."""
    law = module.AdaptiveNNLaw(module.LawParameters(**changes))
    step = law.step
    chunks = [inputs[i:i + 1000] for i in range(0, len(inputs) - 999, 1000)]
    position = [0]

    def run():
        for x in chunks[position[0] % len(chunks)]:
            step(*x, 1e-3)
        position[0] += 1
    return run


def bench_laws(modules: dict, cuts: dict, inputs: list, reps: int) -> dict:
    """{(law, mode or piece cut out): median µs per step}, all interleaved."""
    timers = {(name, mode): law_timer(mod, inputs, **changes)
              for name, mod in modules.items() for mode, changes in MODES}
    timers.update({(name, piece): law_timer(mod, inputs)
                   for name, pieces in cuts.items() for piece, mod in pieces.items()})
    times = {key: [] for key in timers}
    for _ in range(reps):
        for key, run in timers.items():
            times[key].append(timeit.Timer(run, timer=time.process_time).timeit(number=1) / 1000 * 1e6)
    return {key: statistics.median(v) for key, v in times.items()}


def nn_breakdown(module, inputs: list, reps: int) -> list:
    """(piece, ns) for every call of the NN part of ``step``, on the law's own
    arrays after 5 s of ``inputs`` (it mirrors ``AdaptiveNNLaw.step``: keep the
    two in step)."""
    law = module.AdaptiveNNLaw(module.LawParameters())
    for x in inputs[:5000]:
        law.step(*x, 1e-3)
    basis_matrix, features, left, right, slots = law._nn_arrays
    a, b, c, d, e, f, g, h, i, j = inputs[5000]
    exponents = basis_matrix.dot(features)
    scratch = np.empty_like(exponents)  # the law's own L is only read: its state stays valid
    basis = np.exp(exponents, out=slots[0])
    products = basis.dot(left)
    pair = products.dot(right)
    pack, pack_pair = module._PACK_FEATURES, module._PACK_PAIR
    pieces = [
        ("features [X, X*X, 1]: 10 squares + one struct.pack_into",
         lambda: pack(features, 0, a, b, c, d, e, f, g, h, i, j,
                      a * a, b * b, c * c, d * d, e * e, f * f, g * g, h * h, i * i, j * j)),
        (f"exponents: basis_matrix ({basis_matrix.shape[0]}x{basis_matrix.shape[1]}).dot(features, out=H)",
         lambda: basis_matrix.dot(features, out=scratch)),
        ("H = np.exp(exponents, out=H)", lambda: np.exp(exponents, out=scratch)),
        (f"L^T H: H.dot(L ({left.shape[0]}x{left.shape[1]}))", lambda: basis.dot(left)),
        (f"R^T (L^T H): .dot(R ({right.shape[0]}x{right.shape[1]}))", lambda: products.dot(right)),
        ("two floats out: .tolist()", lambda: pair.tolist()),
        ("(35): one row of R, struct.pack_into", lambda: pack_pair(right, 32, a, b)),
        (f"fold every {module._PENDING} steps (per step)", None),
    ]
    out = []
    for label, fn in pieces:
        if fn is None:
            saved = law.get_state()
            n = 2000
            t = min(timeit.Timer(law._fold, timer=time.process_time).repeat(reps, n)) / n / module._PENDING
            law.set_state(saved)
        else:
            n = 20000
            t = min(timeit.Timer(fn, timer=time.process_time).repeat(reps, n)) / n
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
    law_files = {"this tree": ROOT / "fmu_src" / "controller" / "heli_nn_law.py"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_renamed(controller_sources(), "_null", tmp / "null_src", law_tail=NULL_LAW)
        paths = {"floor": build_floor(tmp / "floor"),
                 "this tree, law replaced by a no-op": build_controller_at(tmp / "null_src", "_null", tmp / "null"),
                 "this tree": build_controller(tmp / "tree")}
        inputs = [tuple(row) for row in closed_loop_inputs(paths["this tree"], build_plant(tmp / "tree")).tolist()]
        if args.against:
            rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.against], check=True,
                                 capture_output=True, text=True).stdout.strip()
            write_renamed(controller_sources(args.against), "_rev", tmp / "rev_src")
            paths[rev] = build_controller_at(tmp / "rev_src", "_rev", tmp / "rev")
            sys.path.insert(0, str(tmp / "rev_src"))
            modules[rev] = importlib.import_module("heli_nn_law_rev")
            law_files[rev] = tmp / "rev_src" / "heli_nn_law_rev.py"
        cuts = {name: ablated_laws(law_files[name], tmp / "cuts", f"c{k}") for k, name in enumerate(modules)}
        fmu_times = bench_fmus(paths, inputs, args.steps, args.reps)
        law_times = bench_laws(modules, cuts, inputs, 3 * args.reps)
        pieces = nn_breakdown(modules["this tree"], inputs, 5)

    floor = fmu_times["floor"]
    print(f"# NN controller cost ({platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}; {args.reps} interleaved repetitions of {args.steps} steps; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)\n")
    print("`python bench/bench_law.py " + " ".join(argv if argv is not None else sys.argv[1:]) + "`\n")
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
    print("\n| NN part, in place (the whole law less a copy without the piece), µs | " + " | ".join(modules)
          + " |\n|---|" + "---|" * len(modules))
    for piece, _ in ABLATIONS:
        print(f"| {piece} | " + " | ".join(
            f"{law_times[(name, 'NN + observer')] - law_times[(name, piece)]:.2f}" if piece in cuts[name] else "n/a"
            for name in modules) + " |")
    print("| sum of the pieces (they overlap: a cut also saves some of its neighbours' cache misses) | "
          + " | ".join(f"{sum(law_times[(name, 'NN + observer')] - law_times[(name, piece)] for piece in cuts[name]):.2f}"
                       for name in modules) + " |")
    print("| NN block as a whole (NN + observer less observer only) | " + " | ".join(
        f"{law_times[(name, 'NN + observer')] - law_times[(name, 'observer only')]:.2f}" for name in modules) + " |")
    print("\n| NN part of this tree's law, each call alone | ns (best of 5) |\n|---|---|")
    for label, ns in pieces:
        print(f"| {label} | {ns:.0f} |")
    print(f"| sum | {sum(ns for _, ns in pieces):.0f} |")


if __name__ == "__main__":
    main()
