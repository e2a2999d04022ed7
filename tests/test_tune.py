"""heli-cosim tune: a small study on 2 dask workers, a resume, bad files."""

import csv
import json
import tomllib

import pytest

from helpers import SCENARIOS
from helpers import BASE, TUNE, cli, toml_text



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
    ("warp = { low = 1.0, high = 2.0 }", "", "has no parameter 'warp'"),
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
    names = ("nn_rig", "lqri_rig", "quanser_2dof", "nn_robust", "lqri_robust")
    with FmuSet(fmus) as s:
        specs = {n: load_tune(SCENARIOS / "tuning" / f"{n}.toml") for n in names}
        for spec in specs.values():
            check_against_fmus(spec, s.sections(spec.controller_fmu))
    # tuned against tuned: the same scenarios, plants, objective and budget
    for a, b in (("nn_rig", "lqri_rig"), ("nn_robust", "lqri_robust")):
        nn, lqri = specs[a], specs[b]
        assert [d for _, d, _ in nn.scenarios] == [d for _, d, _ in lqri.scenarios]
        assert nn.plant_spec == lqri.plant_spec and nn.objective == lqri.objective
        assert (nn.trials, nn.sampler, nn.seed, nn.pruner) == (lqri.trials, lqri.sampler, lqri.seed, lqri.pruner)
    rig = specs["nn_rig"]
    assert rig.plant_spec.count == 10 and rig.plant_spec.ranges["thrust_time_constant"] == (0.0, 0.1)
    assert rig.objective.form == "targets" and len(rig.scenarios) == 3


@pytest.mark.slow
def test_an_interrupted_tune_resumes(tune_file, tmp_path, fmus):
    """SIGINT mid-study: exit 130, the journal keeps the finished trials, and
    the same command completes the budget from there."""
    import signal
    import subprocess
    import sys
    from helpers import ROOT
    from helpers import wait_for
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


RIG_PLANTS = """
[plants]
samples = 3
seed = 3
spread = 0.1
[plants.ranges]
thrust_time_constant = [0.0, 0.1]
noise_std = [0.0, 3e-4]
noise_seed = [1, 1000]
[plants.choices]
encoder_counts_pitch = [4096]
encoder_counts_yaw = [8192]
"""


@pytest.mark.slow
def test_pruning_prunes_and_a_torn_journal_resumes_whole(tune_file, tmp_path, fmus):
    """The median pruner stops designs worse than the others after a run; a study
    whose journal lost half of its last record (a power loss) resumes, keeping
    every finished trial."""
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    path = tune_file(parameters='k2 = { low = 1.0, high = 80.0, log = true, keys = ["k2_pitch", "k2_yaw"] }\n'
                                'F = { low = 1.0, high = 60.0, log = true, keys = ["F_pitch", "F_yaw"] }')
    text = path.read_text().replace("trials = 6", "trials = 16\npruner = \"median\"")
    text = text.replace("[plants]\nsamples = 1\nseed = 3\nspread = 0.1\n", RIG_PLANTS)
    path.write_text(text.replace("effort_weight = 1e-4", "saturation_weight = 10.0\nchatter_weight = 1.0"))
    proc = cli("tune", path, "--workers", "2", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    table = rows(out / "trials.csv")
    states = [r["state"] for r in table]
    assert len(table) >= 16 and "pruned" in states and "complete" in states, states
    pruned = [r for r in table if r["state"] == "pruned"]
    assert all(r["status"] == "pruned" and int(r["runs"]) < 4 for r in pruned)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plants"] == 4 and summary["best"]["saturated_pct"] is not None
    # a torn tail: half of the last record
    journal = out / "study.journal"
    data = journal.read_bytes()
    last = data[:-1].rfind(b"\n") + 1
    journal.write_bytes(data[:last + (len(data) - last) // 2])
    proc = cli("tune", path, "--workers", "2", "--trials", "20", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0 and "last record was cut off" in proc.stderr, proc.stderr
    again = rows(out / "trials.csv")
    assert [r["trial"] for r in again[:len(table) - 1]] == [r["trial"] for r in table[:-1]]
    # the trial whose last record was lost is interrupted, its design runs again, and it is not in the budget
    cut = [r for r in again if r["status"] == "interrupted"]
    assert len(cut) == 1 and cut[0]["state"] == "fail", [(r["trial"], r["state"], r["status"]) for r in again]
    design = [c for c in cut[0] if c in ("k2", "F")]
    redone = [r for r in again if int(r["trial"]) > int(cut[0]["trial"]) and all(r[c] == cut[0][c] for c in design)]
    assert redone and redone[0]["status"] != "interrupted"
    assert len([r for r in again if r["status"] != "interrupted"]) >= 20
    # damage in the middle: exit 2 naming the file and the line, nothing appended
    lines = journal.read_bytes().split(b"\n")
    lines[2] = b"{not json"
    journal.write_bytes(b"\n".join(lines))
    size = journal.stat().st_size
    proc = cli("tune", path, "--workers", "2", "--trials", "24", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 2 and f"{journal}: line 3" in proc.stderr and "Traceback" not in proc.stderr
    assert journal.stat().st_size == size


def test_a_second_study_into_a_tune_folder_is_refused(tune_file, tmp_path, fmus):
    from heli_cosim.fileio import claim_folder
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    out.mkdir()
    claim_folder(out, "tune", "small", "0123456789abcdef")  # another study of the same name
    proc = cli("tune", tune_file(), "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 2 and "holds another tune" in proc.stderr and not (out / "study.journal").exists()
    claim_folder(tmp_path / "run", "run", "x") if (tmp_path / "run").mkdir() is None else None
    proc = cli("tune", tune_file(), "--out", tmp_path / "run", "--quiet", "--build-dir", build)
    assert proc.returncode == 2 and "holds the output of heli-cosim run" in proc.stderr


def test_fixed_scenarios_run_first_on_their_own_plant_with_their_own_target():
    from heli_cosim.tune import load_tune
    from heli_cosim.tune.run import planned_runs
    from heli_cosim.tune.spec import Objective
    spec = load_tune(SCENARIOS / "tuning" / "nn_rig.toml")
    plants = [{}] + [{"thrust_time_constant": 0.01 * k} for k in range(1, spec.plant_spec.count)]
    runs = planned_runs(spec, plants)
    assert len(runs) == spec.runs_per_trial == 1 + 3 * 10
    label, _, _, plant, k, target = runs[0]
    assert (label, plant, k, target) == ("paper_references", {}, None, 0.1)
    assert [r[0] for r in runs[1:11]] == ["rig_realism"] * 10 and [r[4] for r in runs[1:11]] == list(range(10))
    # the targets score: the worst ratio to each run's own target
    o = Objective(form="targets")
    worst = dict(rms_deg=0.15, rms_ratio=0.09 / 0.1, effort_v=0, saturated=0.0, chatter_v=0.0, peak_v=0.0,
                 peak_excess_v=0.0)
    assert o.score(worst) == pytest.approx(0.9 + 0.1 * 0.9)
    worst["saturated"] = 0.03  # 3 % against the 2 % target
    assert o.score(worst) == pytest.approx(1.5 + 0.09)


@pytest.mark.parametrize("extra,expect", [
    ('fixed_scenarios = [{ file = "base.toml", rms_target_deg = 0.1 }]\n',
     'fixed_scenarios: an rms_target_deg of its own needs objective.form = "targets"'),
    ('fixed_scenarios = [{ file = "base.toml", colour = 1 }]\n', "fixed_scenarios[0].colour: unknown key"),
    ('fixed_scenarios = ["base.toml"]\n', "fixed_scenarios[0]: must be a table"),
    ('fixed_scenarios = [{ file = "nope.toml" }]\n', "fixed_scenarios[0]: no such scenario file"),
], ids=["own target, weighted", "unknown key", "not a table", "missing file"])
def test_bad_fixed_scenarios_are_named(tune_file, extra, expect):
    from heli_cosim.errors import InputError
    from heli_cosim.tune import load_tune
    path = tune_file()
    path.write_text(path.read_text().replace('name = "small"\n', 'name = "small"\n' + extra))
    with pytest.raises(InputError) as info:
        load_tune(path)
    assert any(expect in m for m in info.value.problems), info.value.problems


@pytest.mark.slow
def test_a_study_that_starts_from_the_scenarios_design(tune_file, tmp_path, fmus):
    """budget.start = "scenario": the first trial is the base scenario's design
    (gamma 0.1, k1 15), so the best is never worse than it."""
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    path = tune_file(extra='start = "scenario"\n')
    proc = cli("tune", path, "--workers", "1", "--trials", "3", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    table = rows(out / "trials.csv")
    first = next(r for r in table if r["trial"] == "0")
    assert (float(first["gamma"]), float(first["k1"])) == (0.1, 15.0)
    assert json.loads((out / "summary.json").read_text())["best"]["score"] <= float(first["score"])
    # the start is part of the study: without it, the same folder is another study, and the message says why
    proc = cli("tune", tune_file(), "--workers", "1", "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 2 and "its start changed" in proc.stderr, proc.stderr


@pytest.mark.parametrize("parameters,controller,expect", [
    ('k1 = { low = 20.0, high = 30.0, keys = ["k1_pitch", "k1_yaw"] }', {},
     'budget.start = "scenario": parameters.k1: k1_pitch = 15.0 ([controller] of base.toml) lies outside the '
     'range [20.0, 30.0]'),
    ('k = { low = 1.0, high = 30.0, keys = ["k1_pitch", "k2_pitch"] }', {},
     "parameters.k: its keys hold different values, and one first trial cannot start from both: k1_pitch = 15.0 "
     "([controller] of base.toml), k2_pitch = 20.0 ([controller] of base.toml)"),
    ('k = { low = 1.0, high = 30.0, keys = ["k1_pitch", "k1_yaw"] }', {"k1_pitch": "fast"},
     "parameters.k: k1_pitch = 'fast' ([controller] of base.toml): must be a number"),
    ('n = { low = 8, high = 64, integer = true, keys = ["nn_nodes"] }', {"nn_nodes": 16.0},
     "parameters.n: nn_nodes = 16.0 ([controller] of base.toml): must be an integer"),
    ('g = { value = 0.5, keys = ["gamma"] }\nk1 = { low = 1.0, high = 30.0, keys = ["k1_pitch"] }', {},
     "parameters.g: is fixed at 0.5, and gamma = 0.1 ([controller] of base.toml)"),
], ids=["outside its range", "keys that differ", "not a number", "integer as a float", "fixed elsewhere"])
def test_a_start_the_ranges_do_not_hold_is_refused(tmp_path, fmus, parameters, controller, expect):
    """Checked before anything runs, every problem at once, each naming the key and where its value is."""
    from heli_cosim.errors import InputError
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.tune import check_against_fmus, load_tune
    data = dict(BASE, name="base", controller={**BASE["controller"], **controller})
    (tmp_path / "base.toml").write_text(toml_text(data))
    path = tmp_path / "small.toml"
    path.write_text(TUNE.format(controller="HeliController", parameters=parameters) + 'start = "scenario"\n')
    spec = load_tune(path)
    with FmuSet(fmus) as s, pytest.raises(InputError) as err:
        check_against_fmus(spec, s.sections(spec.controller_fmu))
    assert any(expect in problem for problem in err.value.problems), err.value.problems


def test_a_start_holds_ints_and_floats_alike(tmp_path, fmus):
    """A TOML integer is the float it spells: k1_pitch = 12 and k1_yaw = 12.0 are one start value."""
    from heli_cosim.fmuset import FmuSet
    from heli_cosim.tune import check_against_fmus, load_tune
    data = dict(BASE, name="base", controller={**BASE["controller"], "k1_pitch": 12, "k1_yaw": 12.0})
    (tmp_path / "base.toml").write_text(toml_text(data))
    path = tmp_path / "small.toml"
    path.write_text(TUNE.format(controller="HeliController",
                                parameters='k1 = { low = 1.0, high = 30.0, keys = ["k1_pitch", "k1_yaw"] }')
                    + 'start = "scenario"\n')
    spec = load_tune(path)
    with FmuSet(fmus) as s:
        check_against_fmus(spec, s.sections(spec.controller_fmu))
    assert spec.first_design == {"k1": 12.0} and isinstance(spec.first_design["k1"], float)
