"""heli_cosim's face: run, load_scenario, derive, sweep and tune, called as a script would."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import heli_cosim
from helpers import BASE, ROOT, TUNE, toml_text
from heli_cosim import InputError


@pytest.fixture(scope="module")
def build_dir(fmus):
    dict(fmus.items())  # every FMU of the build, as ensure_built expects them
    return Path(fmus["HeliPlant"]).parent


def short(**simulation):
    return heli_cosim.derive(heli_cosim.load_scenario("paper_case2"), name="short",
                             simulation=dict({"stop_time": 2.0, "settle_time": 1.0}, **simulation))


def test_importing_the_package_loads_nothing_heavy():
    heavy = "('numpy', 'fmpy', 'matplotlib', 'dask', 'optuna')"
    done = subprocess.run([sys.executable, "-c", f"import sys, heli_cosim; print([m for m in {heavy} "
                           "if m in sys.modules])"], capture_output=True, text=True, cwd=ROOT, check=True)
    assert done.stdout.strip() == "[]"
    assert set(heli_cosim.__all__) >= {"run", "load_scenario", "derive", "sweep", "tune"}
    assert callable(heli_cosim.sweep) and callable(heli_cosim.tune)


def test_run_a_scenario(build_dir, tmp_path):
    result = heli_cosim.run(short(), build_dir=build_dir)
    assert result.complete and result.status.value == "ok" and len(result.data) == 200
    assert result.data["time"][-1] == pytest.approx(1.99)
    again = heli_cosim.run(short(), build_dir=build_dir, fmi=2, out=tmp_path / "run")  # as heli-cosim run writes
    rows = (tmp_path / "run" / "results.csv").read_text().splitlines()
    assert again.complete and len(again.data) == 0 and len(rows) == 1 + len(result.data)  # streamed to the file
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["verdict"]["kind"] == "tracks"


def test_bad_input_raises_before_anything_runs(build_dir, tmp_path):
    with pytest.raises(InputError, match="no_such_scenario"):
        heli_cosim.run("no_such_scenario", build_dir=build_dir)
    with pytest.raises(InputError, match="settle_time"):
        short(settle_time=5.0)
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError):
        heli_cosim.run(short(), build_dir=build_dir, out=tmp_path / "file")


@pytest.mark.slow
def test_sweep_and_tune(build_dir, tmp_path):
    base = dict(BASE, name="base", simulation=dict(BASE["simulation"], stop_time=2.0, settle_time=1.0))
    (tmp_path / "base.toml").write_text(toml_text(base))
    (tmp_path / "small.toml").write_text('name = "small"\nbase = "base.toml"\n[grid]\n"plant.Ma" = [1.0, 1.1]\n')
    summary = heli_cosim.sweep(tmp_path / "small.toml", tmp_path / "sweep", build_dir=build_dir, workers=1)
    assert summary["runs"] == 2 and (tmp_path / "sweep" / "runs.csv").is_file()
    (tmp_path / "tune.toml").write_text(TUNE.format(controller="HeliController",
                                                    parameters="gamma = { low = 0.005, high = 0.1, log = true }"))
    summary = heli_cosim.tune(tmp_path / "tune.toml", tmp_path / "tune", build_dir=build_dir, trials=2, workers=1)
    assert summary["trials"] == 2 and (tmp_path / "tune" / "best.toml").is_file()
