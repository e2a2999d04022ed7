"""heli-cosim tune: a small study on 2 dask workers, a resume, bad files."""

import csv
import json
import tomllib

import pytest

from conftest import SCENARIOS
from test_reliability import BASE, cli, toml_text

TUNE = """
name = "small"
controller_fmu = "{controller}"
scenarios = ["base.toml"]
stop_time = 3.0
settle_time = 1.0
[plants]
samples = 1
seed = 3
spread = 0.1
[parameters]
{parameters}
[objective]
effort_weight = 1e-4
[budget]
trials = 6
seed = 2
"""


@pytest.fixture()
def tune_file(tmp_path):
    data = dict(BASE, name="base")
    (tmp_path / "base.toml").write_text(toml_text(data))

    def make(controller="HeliController", parameters='gamma = { low = 0.005, high = 0.1, log = true }\n'
             'k1 = { low = 5.0, high = 30.0, keys = ["k1_pitch", "k1_yaw"] }', extra=""):
        path = tmp_path / "small.toml"
        path.write_text(TUNE.format(controller=controller, parameters=parameters) + extra)
        return path
    return make


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_a_small_study_on_two_workers_then_a_resume(tune_file, tmp_path, fmus):
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    proc = cli("tune", tune_file(), "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    table = rows(out / "trials.csv")
    assert len(table) >= 6 and {r["status"] for r in table} <= {"ok", "diverged", "failed", "pruned"}
    ok = [r for r in table if r["status"] == "ok"]
    assert ok and all(0.005 <= float(r["gamma"]) <= 0.1 and 5 <= float(r["k1"]) <= 30 for r in ok)
    summary = json.loads((out / "summary.json").read_text())
    best = summary["best"]
    assert best["score"] == min(float(r["score"]) for r in ok)
    assert best["controller"]["k1_pitch"] == best["controller"]["k1_yaw"]  # one value, both keys
    # best.toml is a runnable scenario with the tuned values
    scenario = tomllib.loads((out / "best.toml").read_text())
    assert scenario["controller"]["gamma"] == best["controller"]["gamma"]
    proc = cli("run", out / "best.toml", "--out", tmp_path / "run", "--quiet", "--no-plot", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    for name in ("history.png", "summary.md", "study.journal"):
        assert (out / name).is_file()
    # the same command with a larger budget resumes: earlier trials are kept
    proc = cli("tune", tune_file(), "--workers", "2", "--trials", "9", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    again = rows(out / "trials.csv")
    assert len(again) >= 9 and [r["trial"] for r in again[:len(table)]] == [r["trial"] for r in table]
    assert json.loads((out / "summary.json").read_text())["trials_before"] >= 6


@pytest.mark.parametrize("parameters,extra,expect", [
    ("gamma = { low = 0.1, high = 0.01 }", "", "parameters.gamma: low (0.1) must be below high"),
    ("gamma = { low = -1.0, high = 0.1, log = true }", "", "parameters.gamma.low: must be > 0 on a log scale"),
    ("warp = { low = 1.0, high = 2.0 }", "", "HeliController has no parameter 'warp'"),
    ("gamma = { low = 0.0, high = 0.1 }", "", "parameters.gamma: gamma: must be >= 1e-12"),
    ("gamma = [1, 2]", "", "parameters.gamma: must be a table"),
    ("gamma = { low = 0.01, high = 0.1 }", "\n[extra]\nx = 1\n", "extra: unknown key"),
    ("gamma = { low = 0.01, high = 0.1 }", '\nscenarios = ["nope.toml"]\n', "scenarios"),
], ids=["low>high", "log<=0", "unknown key", "out of FMU range", "not a table", "unknown table", "missing scenario"])
def test_bad_tuning_files_exit_2_and_write_nothing(tune_file, tmp_path, fmus, parameters, extra, expect):
    build = next(iter(fmus.values())).parent
    path = tune_file(parameters=parameters)
    if extra.startswith('\nscenarios'):
        path.write_text(path.read_text().replace('scenarios = ["base.toml"]', 'scenarios = ["nope.toml"]'))
    else:
        path.write_text(path.read_text() + extra)
    proc = cli("tune", path, "--out", tmp_path / "never", "--build-dir", build)
    assert proc.returncode == 2 and expect in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert all(line.startswith("error: ") for line in proc.stderr.strip().splitlines())
    assert not (tmp_path / "never").exists()


def test_an_unreachable_scheduler_is_bad_input_within_seconds(tune_file, tmp_path, fmus):
    build = next(iter(fmus.values())).parent
    proc = cli("tune", tune_file(), "--scheduler", "tcp://127.0.0.1:9", "--out", tmp_path / "o", "--build-dir", build)
    assert proc.returncode == 2 and "--scheduler tcp://127.0.0.1:9" in proc.stderr and "Traceback" not in proc.stderr


def test_the_shipped_tuning_files_are_valid(fmus):
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.tune import check_against_fmus, load_tune
    with FmuSet(fmus) as s:
        specs = [load_tune(SCENARIOS / "tuning" / f"{n}.toml") for n in ("nn_robust", "lqri_robust")]
        for spec in specs:
            check_against_fmus(spec, s.sections(spec.controller_fmu))
    nn, lqri = specs
    # tuned against tuned: the same scenarios, plants, objective and budget
    assert [d for _, d, _ in nn.scenarios] == [d for _, d, _ in lqri.scenarios] and nn.plant_spec == lqri.plant_spec
    assert (nn.trials, nn.effort_weight, nn.failed_score) == (lqri.trials, lqri.effort_weight, lqri.failed_score)


@pytest.mark.slow
def test_an_interrupted_tune_resumes(tune_file, tmp_path, fmus):
    """SIGINT mid-study: exit 130, the journal keeps the finished trials, and
    the same command completes the budget from there."""
    import signal
    import subprocess
    import sys
    from conftest import ROOT
    from test_reliability import wait_for
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    path = tune_file()
    path.write_text(path.read_text().replace("trials = 6", "trials = 40"))
    proc = subprocess.Popen([sys.executable, "-m", "heli_cosim.cli", "tune", str(path), "--workers", "2", "--out",
                             str(out), "--quiet", "--build-dir", str(build)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    journal = out / "study.journal"
    assert wait_for(lambda: journal.is_file() and journal.read_text().count('"state":1') >= 3, proc, timeout=120)
    import os
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "run the same command again to resume" in stderr, stderr
    done = len(rows(out / "trials.csv"))
    assert 0 < done < 40
    proc = cli("tune", path, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    assert len(rows(out / "trials.csv")) >= 40
    assert json.loads((out / "summary.json").read_text())["trials_before"] >= done


def test_shipped_sweep_and_tuning_files_resolve_by_name(tmp_path, monkeypatch):
    from heli_cosim.sweep import load_sweep
    from heli_cosim.tune import load_tune
    monkeypatch.chdir(tmp_path)  # an empty folder: nothing of that name here
    assert load_sweep("robustness_defaults").name == "robustness_defaults"
    assert load_tune("lqri_robust").controller_fmu == "HeliLQRI"
    from heli_cosim.errors import InputError
    with pytest.raises(InputError, match="no such tuning file"):
        load_tune("no_such_tuning")
