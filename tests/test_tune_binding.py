"""A tune folder is bound to its study: its name and its search space.  A
renamed tuning file, a changed file or a journal copied from elsewhere is
refused with what differs; never a second study in the same journal."""

import copy
import json
import shutil

import pytest

from helpers import BASE, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.fileio import OWNER_FILE
from heli_cosim.tune import load_tune
from heli_cosim.tune.run import STUDY_ATTR, STUDY_FILE, bind_journal

TUNE = """name = "{name}"
scenarios = ["base.toml"]
stop_time = 1.0
settle_time = 0.5
[plants]
samples = 1
seed = 3
spread = 0.1
[parameters]
k1_pitch = {{ low = 2.0, high = {high} }}
[budget]
trials = 2
seed = {seed}
pruner = "{pruner}"
"""


def tune_file(folder, name="study_a", high=6.0, seed=2, pruner="hopeless"):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=1.0, settle_time=0.5)
    (folder / "base.toml").write_text(toml_text(data))
    path = folder / f"{name}-{high}-{seed}-{pruner}.toml"
    path.write_text(TUNE.format(name=name, high=high, seed=seed, pruner=pruner))
    return path


def journal(path, name, distribution=None, attr=None):
    lines = [{"op_code": 0, "worker_id": "w", "study_name": name, "directions": [1]}]
    if attr is not None:
        lines.append({"op_code": 2, "worker_id": "w", "study_id": 0, "user_attr": {STUDY_ATTR: attr}})
    if distribution is not None:
        lines += [{"op_code": 4, "worker_id": "w", "study_id": 0, "datetime_start": "2026-01-01T00:00:00"},
                  {"op_code": 5, "worker_id": "w", "trial_id": 0, "param_name": "k1_pitch",
                   "param_value_internal": 3.0, "distribution": json.dumps(distribution)}]
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path


def test_a_journal_of_another_study_name_is_refused(tmp_path):
    spec = load_tune(tune_file(tmp_path))
    with pytest.raises(InputError, match="holds the study 'old_name', not 'study_a'"):
        bind_journal(spec, journal(tmp_path / "j", "old_name"))


def test_a_legacy_journal_over_other_ranges_is_refused_naming_them(tmp_path):
    spec = load_tune(tune_file(tmp_path, high=9.0))
    theirs = {"name": "FloatDistribution", "attributes": {"step": None, "low": 2.0, "high": 6.0, "log": False}}
    with pytest.raises(InputError) as info:
        bind_journal(spec, journal(tmp_path / "j", "study_a", theirs))
    assert "k1_pitch [2.0, 6.0] in the journal, [2.0, 9.0] here" in str(info.value)
    same = load_tune(tune_file(tmp_path, high=6.0))
    bind_journal(same, tmp_path / "j")  # the same space: resumed


@pytest.mark.parametrize("change, part", [(dict(seed=5), "seed"), (dict(pruner="median"), "pruner"),
                                          (dict(high=7.0), "parameter ranges")])
def test_a_bound_journal_says_what_changed(tmp_path, change, part):
    old = load_tune(tune_file(tmp_path))
    new = load_tune(tune_file(tmp_path, **change))
    path = journal(tmp_path / "j", "study_a", attr={"fingerprint": old.fingerprint, "parts": old.parts})
    bind_journal(old, path)
    with pytest.raises(InputError) as info:
        bind_journal(new, path)
    assert f"its {part} changed" in str(info.value)


@pytest.mark.slow
def test_tune_cli_refuses_a_rename_a_change_and_a_foreign_journal(tmp_path, fmus):
    build = next(iter(fmus.values())).parent
    out = tmp_path / "out"
    args = ("--out", out, "--workers", "1", "--quiet", "--build-dir", build)
    proc = cli("tune", tune_file(tmp_path), *args)
    assert proc.returncode == 0, proc.stderr
    before = (out / STUDY_FILE).read_bytes()
    for f, words in ((tune_file(tmp_path, name="study_b"), "'study_a', not 'study_b'"),
                     (tune_file(tmp_path, pruner="none"), "its pruner changed"),
                     (tune_file(tmp_path, high=9.0, seed=4), "its parameter ranges, seed changed")):
        proc = cli("tune", f, *args)
        assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert (out / STUDY_FILE).read_bytes() == before
    assert json.loads((out / OWNER_FILE).read_text())["name"] == "study_a"
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    shutil.copy(out / STUDY_FILE, foreign / STUDY_FILE)  # a journal without its owner file
    proc = cli("tune", tune_file(tmp_path, high=9.0), "--out", foreign, *args[2:])
    assert proc.returncode == 2 and "its parameter ranges changed" in proc.stderr, proc.stderr
    proc = cli("tune", tune_file(tmp_path, name="study_b"), "--out", foreign, *args[2:])
    assert proc.returncode == 2 and "holds the study 'study_a', not 'study_b'" in proc.stderr, proc.stderr
    assert (foreign / STUDY_FILE).read_bytes() == before and not (foreign / OWNER_FILE).exists()
    proc = cli("tune", tune_file(tmp_path), "--out", foreign, "--trials", "3", *args[2:])  # its own: resumed
    assert proc.returncode == 0, proc.stderr
    names = {json.loads(line).get("study_name") for line in (foreign / STUDY_FILE).read_text().splitlines()}
    assert names - {None} == {"study_a"}
