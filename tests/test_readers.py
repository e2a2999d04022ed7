"""Readers of run folders bound what they read and say in one line what is
wrong with an edited folder (exit 2): never a traceback from plot or compare."""

import copy
import json
import shutil

import pytest

from helpers import BASE, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.results import MAX_SUMMARY_BYTES, load_run


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory, fmus):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=0.5, settle_time=0.2)
    folder = tmp_path_factory.mktemp("reader")
    (folder / "s.toml").write_text(toml_text(data))
    proc = cli("run", folder / "s.toml", "--out", folder / "run", "--quiet", "--no-plot",
               "--build-dir", next(iter(fmus.values())).parent)
    assert proc.returncode == 0, proc.stderr
    return folder / "run"


def edit_summary(run, change):
    summary = json.loads((run / "summary.json").read_text())
    change(summary)
    (run / "summary.json").write_text(json.dumps(summary))


def add_column(run, name):
    lines = (run / "results.csv").read_text().split("\n")
    (run / "results.csv").write_text("\n".join(
        (line + f',"{name}"' if i == 0 else line + ",0") if line else line for i, line in enumerate(lines)))


EDITS = {
    "s_max 1e308": (lambda r: edit_summary(r, lambda s: s.update(s_max=1e308)), "s_max"),
    "s_max NaN": (lambda r: edit_summary(r, lambda s: s.update(s_max=float("nan"))), "s_max"),
    "s_max negative": (lambda r: edit_summary(r, lambda s: s.update(s_max=-5)), "s_max"),
    "s_max a string": (lambda r: edit_summary(r, lambda s: s.update(s_max="24")), "s_max"),
    "metrics empty": (lambda r: edit_summary(r, lambda s: s.update(metrics={})), "metrics.settle_time"),
    "no yaw metrics": (lambda r: edit_summary(r, lambda s: s["metrics"].pop("yaw")), "metrics.yaw"),
    "missing metric": (lambda r: edit_summary(r, lambda s: s["metrics"]["pitch"].pop("chatter")),
                       "metrics.pitch.chatter"),
    "infinite metric": (lambda r: edit_summary(r, lambda s: s["metrics"]["pitch"].update(rms_error=1e999)),
                        "metrics.pitch.rms_error"),
    "simulation a list": (lambda r: edit_summary(r, lambda s: s.update(simulation=[1])), "simulation"),
    "start time a list": (lambda r: edit_summary(r, lambda s: s["simulation"].update(start_time=[1])),
                          "simulation.start_time"),
    "repeated column": (lambda r: add_column(r, "theta"), "'theta' appears more than once"),
    "repeated extra column": (lambda r: (add_column(r, "x"), add_column(r, "x")), "'x' appears more than once"),
}


@pytest.mark.parametrize("edit, words", EDITS.values(), ids=EDITS.keys())
def test_an_edited_run_folder_is_one_problem(tmp_path, run_folder, edit, words):
    run = tmp_path / "run"
    shutil.copytree(run_folder, run)
    edit(run)
    with pytest.raises(InputError) as info:
        load_run(run)
    assert len(info.value.problems) == 1 and words in info.value.problems[0], info.value.problems


@pytest.mark.parametrize("label", ["s_max 1e308", "metrics empty", "repeated column", "start time a list"])
def test_plot_and_compare_on_an_edited_folder_exit_2_in_one_line(tmp_path, run_folder, label):
    run = tmp_path / "run"
    shutil.copytree(run_folder, run)
    EDITS[label][0](run)
    for args in (("plot", run), ("compare", run_folder, run, "--out", tmp_path / "c.png"),
                 ("compare", run, run_folder, "--out", tmp_path / "c.png")):
        proc = cli(*args)
        errors = [line for line in proc.stderr.splitlines() if line.startswith("error")]
        assert proc.returncode == 2 and len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_a_huge_summary_is_refused_by_its_size_unread(tmp_path, run_folder):
    run = tmp_path / "run"
    shutil.copytree(run_folder, run)
    with open(run / "summary.json", "r+b") as fh:  # sparse: no disk, and reading it whole would take 400 MB
        fh.truncate(400 << 20)
    with pytest.raises(InputError, match="larger than the 16 MiB"):
        load_run(run)
    assert (run / "summary.json").stat().st_size > MAX_SUMMARY_BYTES
    proc = cli("plot", run)
    assert proc.returncode == 2 and "MiB" in proc.stderr and "Traceback" not in proc.stderr


def test_compare_names_the_fmi_version_of_each_run(tmp_path, run_folder, fmus, fmus3):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=0.5, settle_time=0.2, fmi_version=3)
    (tmp_path / "s3.toml").write_text(toml_text(data))
    proc = cli("run", tmp_path / "s3.toml", "--out", tmp_path / "run3", "--quiet", "--no-plot",
               "--build-dir", next(iter(fmus.values())).parent)
    assert proc.returncode == 0, proc.stderr
    proc = cli("compare", run_folder, tmp_path / "run3", "--out", tmp_path / "c.png")
    assert proc.returncode == 0, proc.stderr
    header = proc.stdout.splitlines()[0]
    assert "(FMI 2.0) pitch" in header and "(FMI 3.0) pitch" in header
    proc = cli("compare", run_folder, run_folder, "--out", tmp_path / "same.png")
    assert proc.returncode == 0 and "FMI" not in proc.stdout.splitlines()[0]  # one version: nothing to tell apart
