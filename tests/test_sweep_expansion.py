"""A sweep's runs are numbered by their place in the expansion, a problem shared
by several runs is said once, plant samples of Integer parameters are checked
at their key, and a grid key applies to a base in an earlier release's spelling."""

import copy
import warnings

import pytest

from helpers import BASE, toml_text
from heli_cosim.errors import DeprecatedSpelling, InputError
from heli_cosim.sweep import expand, load_sweep


def sweep(tmp_path, body, base=None):
    data = copy.deepcopy(BASE) if base is None else base
    data["simulation"].update(stop_time=1.0, settle_time=0.5)
    (tmp_path / "base.toml").write_text(toml_text(data) if isinstance(data, dict) else data)
    (tmp_path / "sw.toml").write_text('base = "base.toml"\n' + body)
    return load_sweep(tmp_path / "sw.toml")


@pytest.mark.parametrize("grid, bad", [([0.01, -1, -2, 0.02, -3], [1, 2, 4]), ([-1, 0.01, 0.02, -2], [0, 3])])
def test_errors_name_the_runs_by_their_place(tmp_path, grid, bad):
    spec = sweep(tmp_path, f'[grid]\n"simulation.output_interval" = {grid}\n')
    with pytest.raises(InputError) as info:
        expand(spec)
    named = sorted(int(p.split("(run ")[1].split(")")[0]) for p in info.value.problems)
    assert named == bad


def test_a_problem_of_every_run_is_said_once_with_the_runs(tmp_path):
    spec = sweep(tmp_path, '[grid]\n"plant.Ma" = [1.0, 1.1, 1.2, 1.4]\n"simulation.settle_time" = [0.999]\n')
    with pytest.raises(InputError) as info:
        expand(spec)
    assert len(info.value.problems) == 1 and "(runs 0-3): simulation.settle_time" in info.value.problems[0]
    spec = sweep(tmp_path, '[grid]\n"simulation.settle_time" = [0.999, 0.3, 0.9995]\n"plant.Ma" = [1.0, 1.1]\n')
    with pytest.raises(InputError) as info:
        expand(spec)
    assert [p.split(": ")[0][-10:] for p in info.value.problems] == ["(runs 0-1)", "(runs 4-5)"]


@pytest.mark.parametrize("table, values", [("choices", "[4096.0]"), ("choices", "[2048, 4096.0]"),
                                           ("ranges", "[4096.0, 8192.0]"), ("choices", "[true]")])
def test_an_integer_plant_parameter_given_floats_is_one_problem_at_its_key(tmp_path, plant_file, controller_file,
                                                                           table, values):
    spec = sweep(tmp_path, f'[plants]\nsamples = 3\nparameters = ["Jp"]\n[plants.{table}]\n'
                           f'encoder_counts_pitch = {values}\n')
    with pytest.raises(InputError) as info:
        expand(spec, {"plant": plant_file, "controller": controller_file})
    assert len(info.value.problems) == 1, info.value.problems
    assert f"sw.toml: plants.{table}.encoder_counts_pitch: " in info.value.problems[0]
    assert "as integers" in info.value.problems[0]


def test_integers_are_accepted(tmp_path, plant_file, controller_file):
    spec = sweep(tmp_path, '[plants]\nsamples = 3\nparameters = ["Jp"]\n[plants.choices]\n'
                           'encoder_counts_pitch = [2048, 4096]\n[plants.ranges]\nnoise_seed = [1, 9]\n')
    runs = expand(spec, {"plant": plant_file, "controller": controller_file})
    drawn = [r.values["plant.encoder_counts_pitch"] for r in runs if "plant.encoder_counts_pitch" in r.values]
    assert len(drawn) == 3 and set(drawn) <= {2048, 4096} and all(type(v) is int for v in drawn)


def test_a_grid_over_reference_pitch_applies_to_a_base_spelled_reference_theta(tmp_path):
    text = toml_text({**copy.deepcopy(BASE), "simulation": {**BASE["simulation"], "stop_time": 1.0,
                                                             "settle_time": 0.5}})
    old = text.replace("[reference.pitch]", "[reference.theta]").replace("[reference.yaw]", "[reference.phi]")
    assert "[reference.theta]" in old
    (tmp_path / "base.toml").write_text(old)
    (tmp_path / "sw.toml").write_text('base = "base.toml"\n[grid]\n"reference.pitch.amplitude" = [0.1, 0.2]\n'
                                      '"reference.yaw.omega" = [0.5]\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runs = expand(load_sweep(tmp_path / "sw.toml"))
    assert [r.scenario["reference"]["pitch"]["amplitude"] for r in runs] == [0.1, 0.2]
    assert all(r.scenario["reference"]["pitch"]["kind"] == "sine" and "theta" not in r.scenario["reference"]
               for r in runs)
    assert any(issubclass(w.category, DeprecatedSpelling) for w in caught)
