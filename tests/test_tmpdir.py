"""heli-cosim under any TMPDIR: odd characters, and nothing left behind.

pythonfmu 0.7 decodes only ``%20`` of the resource URI, so a pythonfmu FMU
extracted under a path with any other percent-encoded character crashed its
host (SIGSEGV); CMake cannot build under ``"`` or ``#``.  Every probe is a
``heli-cosim`` child process with its own TMPDIR (a crash is then an exit
status, not a dead test run), and TEMP set to a second private folder, which
is where the temporary folders go when TMPDIR is unsafe."""

import copy
import csv
import os
import subprocess
import sys

import pytest

from helpers import ROOT
from helpers import BASE, TUNE, toml_text
from heli_cosim.names import FMU_NAMES

ODD = {"e-acute": "é", "apostrophe": "'", "double-quote": '"', "percent": "%", "hash": "#", "question-mark": "?"}


def folders(tmp_path, char=""):
    """(TMPDIR, TEMP): a private TMPDIR named with ``char`` and a plain fallback."""
    tmpdir, temp = tmp_path / f"t{char}mp", tmp_path / "fallback"
    tmpdir.mkdir()
    temp.mkdir()
    return tmpdir, temp


def heli_cosim(*args, tmpdir, temp, timeout=600):
    env = dict(os.environ, TMPDIR=str(tmpdir), TEMP=str(temp))
    proc = subprocess.run([sys.executable, "-m", "heli_cosim.cli", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)
    signalled = f" (killed by signal {-proc.returncode})" if proc.returncode < 0 else ""
    return proc, f"exit {proc.returncode}{signalled}: {proc.stderr[-2000:]}"


def entries(*paths):
    return {str(p): sorted(os.listdir(p)) for p in paths}


def short_scenario(tmp_path, stop_time=0.5):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=stop_time, settle_time=stop_time / 2)
    path = tmp_path / "base.toml"
    path.write_text(toml_text(data))
    return path


@pytest.fixture(scope="module")
def build(fmus):
    return next(iter(fmus.values())).parent


@pytest.mark.parametrize("char", ODD.values(), ids=ODD.keys())
def test_run_under_an_odd_tmpdir(tmp_path, build, char):
    tmpdir, temp = folders(tmp_path, char)
    out = tmp_path / "out"
    proc, why = heli_cosim("run", short_scenario(tmp_path), "--out", out, "--quiet", "--no-plot",
                           "--build-dir", build, tmpdir=tmpdir, temp=temp)
    assert proc.returncode == 0, why
    assert (out / "results.csv").is_file() and (out / "summary.json").is_file()
    assert entries(tmpdir, temp) == {str(tmpdir): [], str(temp): []}


@pytest.mark.slow
@pytest.mark.parametrize("char", ['"', "#"], ids=["double-quote", "hash"])
def test_build_under_an_odd_tmpdir(tmp_path, char):
    tmpdir, temp = folders(tmp_path, char)
    proc, why = heli_cosim("build", "--build-dir", tmp_path / "build", tmpdir=tmpdir, temp=temp)
    assert proc.returncode == 0, why
    fmu_files = sorted(f"{n}.fmu" for n in FMU_NAMES)
    assert sorted(p.name for p in (tmp_path / "build").iterdir()) == fmu_files + ["fmi3"]  # both versions
    assert sorted(p.name for p in (tmp_path / "build" / "fmi3").iterdir()) == fmu_files
    assert entries(tmpdir, temp) == {str(tmpdir): [], str(temp): []}


@pytest.mark.slow
def test_a_sweep_under_an_odd_tmpdir_runs_and_leaves_nothing(tmp_path, build):
    """Two workers under TMPDIR=…/témp: every run is ok (they all 'crashed'
    before), and neither TMPDIR nor the fallback holds anything afterwards
    (each worker's FMU cache and dask's scratch space were left before)."""
    tmpdir, temp = folders(tmp_path, "é")
    short_scenario(tmp_path, stop_time=1.0)
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[monte_carlo]\nsamples = 4\nseed = 1\n'
                                     '[monte_carlo.parameters."plant.Ma"]\ndistribution = "uniform"\n'
                                     'relative = true\nlow = -0.2\nhigh = 0.2\n')
    before = entries(tmpdir, temp)
    out = tmp_path / "out"
    proc, why = heli_cosim("sweep", tmp_path / "s.toml", "--workers", "2", "--out", out, "--quiet",
                           "--build-dir", build, tmpdir=tmpdir, temp=temp)
    assert proc.returncode == 0, why
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [r["status"] for r in rows] == ["ok"] * 4, rows
    assert entries(tmpdir, temp) == before


@pytest.mark.slow
def test_a_tune_leaves_nothing_in_tmpdir(tmp_path, build):
    tmpdir, temp = folders(tmp_path)
    (tmp_path / "base.toml").write_text(toml_text(dict(BASE, name="base")))
    tune = tmp_path / "small.toml"
    tune.write_text(TUNE.format(controller="HeliController", parameters="gamma = { low = 0.005, high = 0.1 }")
                    .replace("stop_time = 3.0", "stop_time = 1.0").replace("settle_time = 1.0", "settle_time = 0.5")
                    .replace("trials = 6", "trials = 3"))
    before = entries(tmpdir, temp)
    proc, why = heli_cosim("tune", tune, "--workers", "2", "--out", tmp_path / "out", "--quiet",
                           "--build-dir", build, tmpdir=tmpdir, temp=temp)
    assert proc.returncode == 0, why
    assert entries(tmpdir, temp) == before


@pytest.mark.slow
def test_a_sweep_whose_worker_is_killed_leaves_nothing(tmp_path, build):
    """Run 5 kills its worker (os._exit: no atexit); its folder is swept by
    the sweep's own process at its end."""
    tmpdir, temp = folders(tmp_path)
    short_scenario(tmp_path, stop_time=0.5)
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[grid]\n"plant.Ma" = [0.45, 0.46, 0.47, 0.48, 0.49, '
                                     '0.50, 0.51, 0.52]\n')
    script = f"""
import os, sys
sys.path.insert(0, {str(ROOT / 'tests')!r})
from pathlib import Path
from heli_cosim.build import ensure_built
from heli_cosim.sweep import expand_with_fmus, load_sweep, run_sweep
from helpers import crash_on_index_5
spec = load_sweep({str(tmp_path / 's.toml')!r})
paths = ensure_built(Path({str(build)!r}))
summary = run_sweep(spec, expand_with_fmus(spec, paths), paths, Path({str(tmp_path / 'out')!r}), workers=2,
                    progress=False, run_function=crash_on_index_5)
print(summary["runs"], flush=True)
"""
    env = dict(os.environ, TMPDIR=str(tmpdir), TEMP=str(temp))
    before = entries(tmpdir, temp)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    statuses = [r["status"] for r in csv.DictReader(open(tmp_path / "out" / "runs.csv"))]
    assert statuses.count("crashed") == 1 and statuses.count("ok") == 7
    assert entries(tmpdir, temp) == before
