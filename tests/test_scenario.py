"""Scenario parsing and validation: every problem reported with its key path."""

import copy
import tomllib

import pytest

from heli_cosim.errors import InputError
from heli_cosim.scenario import check_overrides, load_scenario, parse_scenario
from heli_cosim.signals import Sine, SmoothStep, Table

from helpers import SCENARIOS, cli

BASE = {"simulation": {"stop_time": 2.0, "step_size": 0.001}}


def test_paper_scenarios_load():
    s1 = load_scenario(SCENARIOS / "paper_case1.toml")
    s2 = load_scenario(SCENARIOS / "paper_case2.toml")
    assert s1.n_steps == 40000 and s1.record_every == 10 and s1.settle_time == 10.0
    assert s1.controller["use_observer"] is True and s2.controller["use_observer"] is False
    assert isinstance(s1.references["yaw"], Sine)
    assert len(s1.disturbances["yaw"].terms) == 2
    data1, data2 = (tomllib.loads(p.read_text()) for p in (s1.source, s2.source))
    data2["controller"]["use_observer"] = True
    data1.pop("name"), data2.pop("name"), data1.pop("description"), data2.pop("description")
    assert data1 == data2  # case 2 differs from case 1 only by the observer


def test_defaults():
    s = parse_scenario(copy.deepcopy(BASE))
    assert s.output_interval == 0.01 and s.start_time == 0.0
    assert s.disturbances["pitch"].evaluate([1.0])[0][0] == 0.0


def with_(path, value):
    data = copy.deepcopy(BASE)
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    if value is DELETE:
        node.pop(keys[-1])
    else:
        node[keys[-1]] = value
    return data


DELETE = object()


@pytest.mark.parametrize("path,value,expect", [
    ("simulation.step_size", 0.0, "simulation.step_size: must be > 0"),
    ("simulation.step_size", -1e-3, "simulation.step_size: must be > 0"),
    ("simulation.step_size", "fast", "simulation.step_size: must be a number"),
    ("simulation.stop_time", DELETE, "simulation.stop_time: missing"),
    ("simulation.stop_time", -1.0, "simulation.stop_time: must be greater than start_time"),
    ("simulation.stop_time", float("inf"), "simulation.stop_time: must be finite"),
    ("simulation.stop_time", 1e300, "absurd"),
    ("simulation.output_interval", 0.0015, "simulation.output_interval: must be a whole multiple"),
    ("simulation.step_size", 0.0007, "does not divide"),
    ("simulation.settle_time", 5.0, "simulation.settle_time: must be shorter than the run"),
    ("simulation.speed", 1, "simulation.speed: unknown key"),
    ("colour", "red", "colour: unknown key"),
    ("reference.pitch", {"kind": "square"}, "reference.pitch.kind: must be one of"),
    ("reference.pitch", {"kind": "none"}, "reference.pitch.kind: must be one of"),
    ("reference.pitch", {"kind": "sine", "amplitude": 1.0}, "reference.pitch.omega: missing"),
    ("reference.pitch", {"kind": "sine", "amplitude": True, "omega": 1.0}, "reference.pitch.amplitude: must be a number"),
    ("reference.yaw", {"kind": "step", "final": 1.0, "time": 1.0, "rise_time": 0.0}, "reference.yaw.rise_time: must be > 0"),
    ("reference.yaw", {"kind": "table", "file": "missing.csv"}, "reference.yaw.file: table file"),
    ("disturbance.yaw", {"kind": "sine", "terms": [{"amplitude": 1.0}]}, "disturbance.yaw.terms[0].omega: missing"),
    ("disturbance.roll", {"kind": "none"}, "disturbance.roll: unknown key"),
    ("plant.Ma", [1, 2], "plant.Ma: must be a single value"),
    ("name", "../x", "name: must be a non-empty string"),
], ids=lambda v: v if isinstance(v, str) else None)
def test_each_problem_names_its_key(path, value, expect):
    with pytest.raises(InputError) as info:
        parse_scenario(with_(path, value), where="case.toml")
    assert len(info.value.problems) == 1, info.value.problems
    assert info.value.problems[0].startswith("case.toml: ")
    assert expect in info.value.problems[0]


def test_all_problems_at_once():
    data = {"simulation": {"stop_time": "x", "step_size": -1}, "reference": {"pitch": {"kind": "?"}},
            "bogus": 1}
    with pytest.raises(InputError) as info:
        parse_scenario(data, where="f.toml")
    assert len(info.value.problems) == 4


def test_invalid_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\nstop_time = 1")
    with pytest.raises(InputError, match="invalid TOML"):
        load_scenario(bad)
    with pytest.raises(InputError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_table_and_step_signals(tmp_path):
    (tmp_path / "ref.csv").write_text("time,value\n0,0\n1,0.1\n2,0.1\n")
    (tmp_path / "s.toml").write_text(
        '[simulation]\nstop_time = 2.0\nstep_size = 0.001\n'
        '[reference.pitch]\nkind = "table"\nfile = "ref.csv"\n'
        '[reference.yaw]\nkind = "step"\nfinal = 0.5\ntime = 0.5\nrise_time = 1.0\n')
    s = load_scenario(tmp_path / "s.toml")
    assert isinstance(s.references["pitch"], Table) and isinstance(s.references["yaw"], SmoothStep)
    (tmp_path / "ref.csv").write_text("time,value\n0,0\n0,0.1\n")
    with pytest.raises(InputError, match="strictly increasing"):
        load_scenario(tmp_path / "s.toml")


def test_overrides_checked_against_model_descriptions(controller_file, plant_file):
    data = copy.deepcopy(BASE)
    data["plant"] = {"Ma": 1.2, "Jp": -0.1, "mass": 3.0}
    data["controller"] = {"nn_nodes": 0, "use_nn": 1, "gamma": float("nan"), "k1_pitch": 20}
    s = parse_scenario(data, where="o.toml")
    s.source = "o.toml"
    with pytest.raises(InputError) as info:
        check_overrides(s, {"plant": plant_file, "controller": controller_file})
    problems = info.value.problems
    assert len(problems) == 5, problems
    text = "\n".join(problems)
    for key in ("plant.Jp", "plant.mass", "controller.nn_nodes", "controller.use_nn", "controller.gamma"):
        assert f"o.toml: {key}:" in text


def test_controller_fmu_and_filtered_step_keys():
    from heli_cosim.signals import FilteredStep
    data = copy.deepcopy(BASE)
    data["controller_fmu"] = "HeliLQRI"
    data["reference"] = {"pitch": {"kind": "filtered_step", "final": 0.2, "time": 1.0, "omega_n": 2.0}}
    s = parse_scenario(data)
    assert s.controller_fmu == "HeliLQRI" and isinstance(s.references["pitch"], FilteredStep)
    bad = copy.deepcopy(data)
    bad["controller_fmu"] = "PID"
    bad["reference"]["pitch"]["omega_n"] = 0.0
    with pytest.raises(InputError) as info:
        parse_scenario(bad, where="k.toml")
    text = "\n".join(info.value.problems)
    assert "k.toml: controller_fmu: must be one of HeliController, HeliLQRI" in text
    assert "k.toml: reference.pitch.omega_n: must be > 0" in text


@pytest.mark.parametrize("name", ["paper_case1", "paper_case2", "step_setpoints", "plant_mismatch",
                                  "sensor_realism", "gust"])
def test_every_scenario_file_is_valid(name, controller_file, plant_file):
    s = load_scenario(SCENARIOS / f"{name}.toml")
    check_overrides(s, {"plant": plant_file, "controller": controller_file})


def test_an_earlier_release_spelling_is_read_with_a_notice(tmp_path):
    """[reference.theta] / [reference.phi] mean [reference.pitch] / [reference.yaw] for one more release."""
    import warnings
    from heli_cosim.errors import DeprecatedSpelling
    new = (SCENARIOS / "paper_case2.toml").read_text()
    old = new.replace("[reference.pitch]", "[reference.theta]").replace("[reference.yaw]", "[reference.phi]")
    (tmp_path / "old.toml").write_text(old)
    (tmp_path / "new.toml").write_text(new)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = load_scenario(tmp_path / "old.toml")
    b = load_scenario(tmp_path / "new.toml")
    assert sorted(str(w.message).split(": ")[1] for w in caught if w.category is DeprecatedSpelling) == \
        ["reference.phi", "reference.theta"]
    assert a.data["reference"] == b.data["reference"]  # the same scenario, the same run keys
    both = dict(a.data, reference={"theta": {"kind": "constant", "value": 0.1},
                                   "pitch": {"kind": "constant", "value": 0.2}})
    with pytest.raises(InputError, match="reference.theta: the same axis as reference.pitch"):
        parse_scenario(both, "x.toml")


def test_the_cli_prints_the_notice_once_and_runs(tmp_path, fmus):
    old = (SCENARIOS / "paper_case2.toml").read_text().replace("[reference.pitch]", "[reference.theta]") \
        .replace("stop_time = 40.0", "stop_time = 1.0").replace("settle_time = 10.0", "settle_time = 0.5")
    (tmp_path / "old.toml").write_text(old)
    proc = cli("run", tmp_path / "old.toml", "--out", tmp_path / "r", "--quiet", "--no-plot",
               "--build-dir", next(iter(fmus.values())).parent)
    assert proc.returncode == 0, proc.stderr
    notices = [line for line in proc.stderr.splitlines() if line.startswith("notice: ")]
    assert len(notices) == 1 and "reference.theta: a deprecated spelling" in notices[0]
