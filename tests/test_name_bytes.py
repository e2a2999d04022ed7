"""Names that become file and folder names are checked in bytes, against the
file system's limit, and with what is appended to them, before any work."""

import copy

import pytest

from helpers import BASE, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.scenario import parse_scenario
from heli_cosim.validation import MAX_NAME_BYTES, NAME_MAX_BYTES, name_problem

HELICOPTER = "\U0001F681"  # 4 bytes in UTF-8


@pytest.mark.parametrize("name", [HELICOPTER * 70, HELICOPTER * 58, "\u4e2d" * 77, "a" * 20 + "\u4e2d" * 70],
                         ids=["70 emoji", "58 emoji", "77 three-byte", "mixed"])
def test_a_name_within_100_characters_but_too_many_bytes_is_refused(name):
    assert len(name) <= 100 and len(name.encode()) > MAX_NAME_BYTES
    problem = name_problem(name)
    assert problem and "bytes" in problem
    with pytest.raises(InputError) as info:
        parse_scenario({**copy.deepcopy(BASE), "name": name}, "f.toml")
    assert len(info.value.problems) == 1 and info.value.problems[0].startswith("f.toml: name: ")


def test_the_byte_limit_leaves_room_for_every_file_made_from_a_name(tmp_path):
    name = "x" * MAX_NAME_BYTES
    assert name_problem(name + "y") and not name_problem("x" * 100)
    longest = f".{name}.ssp.4194304.abcdefgh.part"  # the default SSP package's temporary file
    assert len(longest.encode()) <= NAME_MAX_BYTES
    (tmp_path / longest).write_text("")  # the file system takes it


@pytest.mark.parametrize("length, ok", [(95, True), (96, False), (100, False)])
def test_a_tune_name_leaves_room_for_its_best_design(tmp_path, length, ok):
    from heli_cosim.tune import load_tune
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=1.0, settle_time=0.5)
    (tmp_path / "base.toml").write_text(toml_text(data))
    f = tmp_path / "t.toml"
    f.write_text(f'name = "{"t" * length}"\nscenarios = ["base.toml"]\n[parameters]\nk1_pitch = {{ low = 2.0, '
                 'high = 6.0 }\n')
    if ok:
        assert load_tune(f).name == "t" * length
        return
    with pytest.raises(InputError) as info:
        load_tune(f)
    assert len(info.value.problems) == 1 and f"{f}: name: " in info.value.problems[0]
    assert "_best" in info.value.problems[0]


def test_run_refuses_a_long_name_in_bytes_before_anything_is_written(tmp_path):
    data = copy.deepcopy(BASE)
    data["name"] = HELICOPTER * 70
    (tmp_path / "s.toml").write_text(toml_text(data))
    proc = cli("run", tmp_path / "s.toml", "--build-dir", tmp_path / "no-build")  # default --out: results/NAME
    assert proc.returncode == 2 and "bytes" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]  # nothing built, nothing written
