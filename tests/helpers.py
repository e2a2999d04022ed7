"""What several test modules share: paths, the CLI as a child process, a
scenario to start from, the project's own TOML writer, polling on a child,
and run functions for sweep workers.  Test modules import from here, never
from each other or from conftest."""

import os
import subprocess
import sys
import time
from pathlib import Path

from heli_cosim.scenario import load_scenario
from heli_cosim.tomlwrite import dumps as toml_text  # the writer best.toml uses: one TOML writer

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
# The laws are plain modules inside fmu_src/ (they ship inside the FMUs).
LAW_PATHS = [ROOT / "fmu_src" / "controller", ROOT / "fmu_src" / "lqri", ROOT / "fmu_src" / "common"]

BASE = load_scenario(SCENARIOS / "paper_case2.toml").data  # a scenario to derive test files from

__all__ = ["ROOT", "SCENARIOS", "LAW_PATHS", "BASE", "toml_text", "cli", "wait_for", "crash_on_index_5"]


def cli(*args, **kw):
    """``heli-cosim ARGS`` in a child process (text output captured)."""
    return subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=kw.pop("cwd", ROOT), timeout=kw.pop("timeout", 300), **kw)


def wait_for(predicate, proc, timeout=60.0):
    """Wait until ``predicate()`` holds while ``proc`` runs (False when it ends
    first or the time is up).  The tick is a wait on the child process itself."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        try:
            proc.wait(timeout=0.05)
            return predicate()
        except subprocess.TimeoutExpired:
            pass
    return False


def crash_on_index_5(fmu_blobs, run):
    """A sweep run function: the real run, except that run 5 kills its worker process."""
    from heli_cosim.sweep import execute_run
    if run["index"] == 5:
        os._exit(17)
    return execute_run(fmu_blobs, run)
