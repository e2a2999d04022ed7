"""Soak: one hour of simulated time at 1 kHz (3.6 million steps) through the
master, recording every 10 ms.  Prints the RSS growth, the time-stamp drift
and the bounds of the result.  Not part of the test run.

    python bench/soak.py [--hours 1.0]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from heli_cosim.build import build_all  # noqa: E402
from heli_cosim.fmu import FmuFile  # noqa: E402
from heli_cosim.master import Master  # noqa: E402
from heli_cosim.results import CsvSink  # noqa: E402
from heli_cosim.scenario import load_scenario, parse_scenario  # noqa: E402


def load_run_csv(path):
    from fmpy.util import read_csv
    return read_csv(str(path))


def rss_mb() -> float:
    """Current resident set size [MB] (from /proc, Linux)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hours", type=float, default=1.0)
    args = ap.parse_args(argv)
    stop = 3600.0 * args.hours
    data = json.loads(json.dumps(load_scenario(ROOT / "scenarios" / "paper_case2.toml").data))
    data["simulation"].update(stop_time=stop, output_interval=0.01)
    scenario = parse_scenario(data)
    samples = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_all(Path(tmp))
        with FmuFile(paths["HeliController"]) as cf, FmuFile(paths["HeliPlant"]) as pf, Master(cf, pf) as m:
            # Warm up (imports, first allocations), then measure around the long run.
            m.run(parse_scenario({**data, "simulation": {**data["simulation"], "stop_time": 1.0, "settle_time": 0.5}}))
            rss_before = rss_mb()
            started = time.perf_counter()
            # Streamed to disk, as `heli-cosim run` does.
            sink = CsvSink(Path(tmp) / "results.csv", scenario.n_steps // scenario.record_every,
                           scenario.settle_time, scenario.output_interval)
            result = m.run(scenario, progress=lambda n, total: samples.append((n, rss_mb())), sink=sink)
            wall = time.perf_counter() - started
            sink.close()
            rss_after = rss_mb()
            d = load_run_csv(sink.path)
    n = len(d)
    expected = np.arange(n) * 0.01
    drift = float(np.max(np.abs(d["time"] - expected)))
    peak_loop = max(r for _, r in samples) if samples else rss_after
    print(f"soak: {result.steps_done} steps ({stop:g} s simulated) in {wall:.1f} s wall "
          f"(x{stop / wall:.0f} real time), complete = {result.complete}")
    print(f"rows recorded: {n}, streamed to disk; metrics {json.dumps(sink.metrics.result()['pitch'])}")
    print(f"RSS before {rss_before:.1f} MB, peak during the run {peak_loop:.1f} MB, after the run "
          f"{rss_after:.1f} MB: growth {rss_after - rss_before:.1f} MB (target < 20 MB)")
    print(f"last time stamp {d['time'][-1]!r} s; max |time - n * 0.01| = {drift:.3g} s")
    print(f"bounded: max |theta| = {np.degrees(np.abs(d['theta']).max()):.2f} deg, max |phi| = "
          f"{np.degrees(np.abs(d['phi']).max()):.2f} deg, max |sat(u)| = "
          f"{max(np.abs(d['Vp']).max(), np.abs(d['Vy']).max()):.2f} V, all finite = "
          f"{bool(np.all(np.isfinite(d.view(np.float64))))}")


if __name__ == "__main__":
    main()
