"""The Python API refuses arguments of the wrong kind with a TypeError, and bad
values with an InputError, each naming the argument."""

import copy

import pytest

from helpers import BASE
from heli_cosim.errors import InputError
from heli_cosim.fmuset import FmuSet
from heli_cosim.results import run_to_folder
from heli_cosim.scenario import derive, parse_scenario


@pytest.mark.parametrize("kwargs, words", [
    (dict(base="scenarios/paper_case1.toml"), "base must be a Scenario"),
    (dict(base=42), "base must be a Scenario"),
    (dict(base=BASE, plant=[("Ma", 1.0)]), "plant must be a mapping"),
    (dict(base=BASE, assign="plant.Ma=1"), "assign must be a mapping"),
    (dict(base=BASE, name=3), "name must be a string"),
    (dict(base=BASE, controller_fmu=["HeliLQRI"]), "controller_fmu must be a string"),
], ids=["path", "number", "plant list", "assign string", "name number", "controller list"])
def test_derive_names_the_argument_of_the_wrong_kind(kwargs, words):
    base = kwargs.pop("base")
    with pytest.raises(TypeError, match=words):
        derive(base, **kwargs)


def test_derive_still_reads_a_mapping_and_a_scenario():
    s = derive(BASE, name="x", plant={"Ma": 1.2})
    assert s.name == "x" and s.plant["Ma"] == 1.2
    assert derive(s, controller={"S_max": 20.0}).controller["S_max"] == 20.0


@pytest.fixture(scope="module")
def short():
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=0.2, settle_time=0.1)
    return parse_scenario(data)


def test_run_to_folder_names_its_arguments(tmp_path, fmus, short):
    (tmp_path / "file").write_text("x")
    with FmuSet(fmus) as set_:
        with pytest.raises(TypeError, match="scenario must be a Scenario"):
            run_to_folder(set_, "scenarios/paper_case1.toml", tmp_path / "a")
        with pytest.raises(TypeError, match="out_dir must be a path"):
            run_to_folder(set_, short, 3)
        with pytest.raises(InputError, match="out_dir .*file: is not a folder"):
            run_to_folder(set_, short, tmp_path / "file")
        with pytest.raises(InputError, match="out_dir .*build folder"):
            run_to_folder(set_, short, next(iter(fmus.values())).parent / "runs")
        (tmp_path / "mine").mkdir()
        (tmp_path / "mine" / "notes.txt").write_text("x")
        with pytest.raises(InputError, match="did not write"):
            run_to_folder(set_, short, tmp_path / "mine")
        record = run_to_folder(set_, short, tmp_path / "mine", plot=False, force=True)
        assert record.result.complete and (tmp_path / "mine" / "notes.txt").read_text() == "x"
    assert not (tmp_path / "a").exists()
