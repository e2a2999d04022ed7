"""Identification's cost on a 60 s log at 1 kHz (printed, never asserted).

The log is a `heli-cosim excite` experiment on the Quanser rig
(``scenarios/quanser_2dof.toml``: encoders 4096 / 8192, 1e-4 rad noise, a
50 ms lag, stops), run by the co-simulation master on the real FMUs; the fit
is told Ma, la and Jy.  Printed: the wall and process CPU time of each stage
(reading, starting values, the fit and, within it, the simulator, the
uncertainty, the validation fit), the evaluations, and the errors against the
truth, so that a faster fit that is wrong shows.

    python bench/bench_identify.py [--build-dir build] [--log RUN] [--duration 60]

Run from the checkout's root (``python -m`` style imports of this tree).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TRUTH = {"Jp": 0.0384, "Dp": 0.8, "Dy": 0.318, "Kpp": 0.204, "Kpy": 0.0068, "Kyp": 0.0219, "Kyy": 0.072,
         "thrust_time_constant": 0.05}
FIXED = {"Ma": 1.3872, "la": 0.186, "Jy": 0.0432}


def experiment_log(build: Path, folder: Path, duration: float) -> Path:
    from heli_cosim.build import ensure_built, nominal_table1
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.identify.excite import experiment, nominal_of
    from heli_cosim.results import run_to_folder
    from heli_cosim.scenario import load_scenario, parse_scenario
    rig = load_scenario(ROOT / "scenarios" / "quanser_2dof.toml").data
    data, _ = experiment(rig, nominal_of(rig, nominal_table1()), duration=duration, name="bench_identify")
    scenario = parse_scenario(data, "<bench>", folder)
    paths = ensure_built(build, fmi=2)
    with FmuSet(paths, 2) as fmus:
        run_to_folder(fmus, scenario, folder / "run", plot=False)
    return folder / "run"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=str(ROOT / "build"))
    ap.add_argument("--log", help="an existing run folder to identify (default: run the experiment first)")
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    from heli_cosim.identify.fit import FitOptions, identify
    from heli_cosim.identify.logs import LogFormat, read_logs
    from heli_cosim.identify.model import Rig
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(args.log) if args.log else experiment_log(Path(args.build_dir), Path(tmp), args.duration)
        rig = Rig(24.0, -0.65, 0.65, 4096, 8192, 1e-4)
        w0, c0 = time.perf_counter(), time.process_time()
        logs = read_logs([log], LogFormat(), rig)
        read_wall = time.perf_counter() - w0
        result = identify(logs, rig, FIXED, FitOptions(), keep_traces=False)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    n = len(logs[0].time)
    print(f"identify: {n} samples ({logs[0].time[-1] - logs[0].time[0]:.0f} s at "
          f"{1 / (logs[0].time[1] - logs[0].time[0]):.0f} Hz), {result.segments['estimation']} + "
          f"{result.segments['validation']} segments, {result.nfev} evaluations")
    print(f"total {wall:.1f} s wall, {cpu:.1f} s CPU ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f})")
    t = result.timings
    rows = [("read the log", read_wall), ("starting values (regression)", t["start"]),
            ("fit (early spectrum check, least squares)", t["fit"]), ("  of which the simulator", t["fit_simulation"]),
            ("  of which the rest (trust region, SVD)", t["fit"] - t["fit_simulation"]),
            ("uncertainty (Jacobian, bootstrap, spectrum)", t["uncertainty"]),
            ("validation (initial states, fit %)", t["validation"])]
    for name, sec in rows:
        print(f"  {name:<46} {sec:6.2f} s")
    for name, truth in TRUTH.items():
        print(f"  {name:<22} {result.estimate[name]:.6g} (truth {truth:g}, {100 * (result.estimate[name] / truth - 1):+.3f} %)")
    print(f"  fit %: estimation {result.fit_estimation}, validation {result.fit_validation}")


if __name__ == "__main__":
    main()
