"""The one rule of every command that writes: an output is never one of the
command's inputs or a file of the build folder; an existing file or a folder
holding other files is taken only when this tool made it for the same work
(or with --force)."""

import copy
import os

import pytest

from helpers import BASE, cli, toml_text
from heli_cosim.errors import InputError
from heli_cosim.fileio import (OWNER_FILE, atomic_write, claim_folder, output_file_problems,
                               output_folder_problems, write_owner)


@pytest.fixture(scope="module")
def build(fmus):
    return next(iter(fmus.values())).parent


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    data = copy.deepcopy(BASE)
    data["name"] = "short"
    data["simulation"].update(stop_time=0.5, settle_time=0.2)
    path = tmp_path_factory.mktemp("sc") / "short.toml"
    path.write_text(toml_text(data))
    return path


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory, scenario, build):
    out = tmp_path_factory.mktemp("runs") / "short"
    proc = cli("run", scenario, "--out", out, "--quiet", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr
    return out


def refused(proc, *words):
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error")]
    assert len(errors) == 1 and all(w in errors[0] for w in words), proc.stderr


def test_a_file_output_is_never_an_input_or_a_built_fmu(tmp_path, scenario, run_folder, build):
    before = {p: p.read_bytes() for p in (scenario, run_folder / "results.csv", run_folder / "summary.json",
                                          build / "HeliPlant.fmu")}
    refused(cli("export-ssp", scenario, "--out", scenario, "--build-dir", build, "--force"), "inputs")
    refused(cli("plot", run_folder, "--out", run_folder / "results.csv", "--force"), "inputs")
    refused(cli("compare", run_folder, run_folder, "--out", run_folder / "summary.json"), "inputs")
    refused(cli("export-ssp", scenario, "--out", build / "HeliPlant.fmu", "--build-dir", build, "--force"),
            "built FMU")
    assert all(p.read_bytes() == data for p, data in before.items())


@pytest.mark.parametrize("command", ["plot", "export-ssp"])
def test_an_existing_file_not_ours_is_replaced_only_with_force(tmp_path, scenario, run_folder, build, command):
    mine = tmp_path / "notes.txt"
    mine.write_text("my notes")
    args = (["plot", run_folder] if command == "plot" else ["export-ssp", scenario, "--build-dir", build])
    refused(cli(*args, "--out", mine), "--force")
    assert mine.read_text() == "my notes"
    proc = cli(*args, "--out", mine, "--force")
    assert proc.returncode == 0, proc.stderr
    assert mine.read_bytes() != b"my notes"
    proc = cli(*args, "--out", mine)  # now ours: replaced without --force
    assert proc.returncode == 0, proc.stderr


def test_run_takes_a_folder_only_when_empty_or_its_own(tmp_path, scenario, run_folder, build):
    user = tmp_path / "user"
    user.mkdir()
    (user / "results.csv").write_text("my,data\n")
    refused(cli("run", scenario, "--out", user, "--quiet", "--build-dir", build), "did not write", "--force")
    assert (user / "results.csv").read_text() == "my,data\n" and not (user / OWNER_FILE).exists()
    refused(cli("run", scenario, "--out", build, "--quiet", "--build-dir", build, "--force"), "build folder")
    refused(cli("run", scenario, "--out", build / "fmi3" / "x", "--quiet", "--build-dir", build), "build folder")
    other = scenario.with_name("other.toml")
    other.write_text(scenario.read_text().replace('name = "short"', 'name = "other"'))
    refused(cli("run", other, "--out", run_folder, "--quiet", "--build-dir", build), "'short'", "'other'")
    empty = tmp_path / "empty"
    empty.mkdir()
    for out in (run_folder, empty):
        proc = cli("run", scenario, "--out", out, "--quiet", "--no-plot", "--build-dir", build)
        assert proc.returncode == 0, proc.stderr
    proc = cli("run", scenario, "--out", user, "--quiet", "--no-plot", "--build-dir", build, "--force")
    assert proc.returncode == 0 and (user / OWNER_FILE).exists(), proc.stderr


def test_a_legacy_run_folder_of_the_same_scenario_is_adopted(tmp_path, scenario, run_folder, build):
    import shutil
    old = tmp_path / "old"
    shutil.copytree(run_folder, old)
    (old / OWNER_FILE).unlink()  # written before folders had owners
    proc = cli("run", scenario, "--out", old, "--quiet", "--no-plot", "--build-dir", build)
    assert proc.returncode == 0, proc.stderr


def test_claim_folder_rule(tmp_path):
    folder = tmp_path / "f"
    folder.mkdir()
    claim_folder(folder, "sweep", "a", "fp1", parts={"grid": "1", "seed": 0})
    claim_folder(folder, "sweep", "a", "fp1", parts={"grid": "1", "seed": 0})  # the same: taken again
    for kind, name, fp, parts, words in (("tune", "a", "fp1", None, "not of a tune"),
                                         ("sweep", "b", "fp1", None, "'a', not 'b'"),
                                         ("sweep", "a", "fp2", {"grid": "1", "seed": 1}, "its seed changed")):
        with pytest.raises(InputError) as info:
            claim_folder(folder, kind, name, fp, parts=parts, force=True)  # --force never takes another's folder
        assert words in str(info.value)
    loose = tmp_path / "loose"
    loose.mkdir()
    (loose / "x.txt").write_text("x")
    with pytest.raises(InputError, match="did not write"):
        claim_folder(loose, "run", "s")
    claim_folder(loose, "run", "s", adopt=lambda f: (f / "x.txt").is_file(), write=False)
    claim_folder(loose, "run", "s", force=True)
    assert (loose / OWNER_FILE).is_file()
    lonely = tmp_path / "lonely"
    lonely.mkdir()
    (lonely / ".heli-cosim.lock").write_text("1")
    (lonely / ".results.csv.1.abcdefgh.part").write_text("")
    claim_folder(lonely, "run", "s")  # only this tool's lock and leftovers: empty
    write_owner(lonely, "run", "s")


def test_output_problem_functions(tmp_path):
    build = tmp_path / "build"
    (build / "fmi3").mkdir(parents=True)
    (build / "HeliPlant.fmu").write_bytes(b"PK")
    assert output_folder_problems(build / "fmi3", "--out", [build])
    assert not output_folder_problems(tmp_path / "elsewhere", "--out", [build])
    inp = tmp_path / "in.toml"
    inp.write_text("x")
    assert "inputs" in output_file_problems(inp, "--out", inputs=[inp], force=True)[0]
    assert "built FMU" in output_file_problems(build / "HeliPlant.fmu", "--out", build_dirs=[build], force=True)[0]
    assert "built FMU" in output_file_problems(build / "new.fmu", "--out", build_dirs=[build])[0]
    assert not output_file_problems(build / "new.ssp", "--out", build_dirs=[build])
    assert output_file_problems(inp, "--out") and not output_file_problems(inp, "--out", force=True)
    assert not output_file_problems(inp, "--out", ours=lambda p: True)


def test_a_write_error_names_the_target_when_the_rename_fails(tmp_path):
    target = tmp_path / "target"
    target.mkdir()
    (target / "inside").write_text("x")  # a non-empty folder cannot be replaced by a file
    with pytest.raises(OSError) as info:
        with atomic_write(target, "wb") as fh:
            fh.write(b"x")
    assert info.value.filename == str(target) and ".part" not in str(info.value)
    assert not list(tmp_path.glob("*.part"))


def test_export_ssp_says_how_other_masters_couple_a_gauss_seidel_scenario(tmp_path, scenario, build):
    proc = cli("export-ssp", scenario, "--out", tmp_path / "gs.ssp", "--build-dir", build)
    assert proc.returncode == 0 and "Jacobi" in proc.stderr and "gauss-seidel" in proc.stderr, proc.stderr
    jacobi = tmp_path / "j.toml"
    jacobi.write_text(scenario.read_text().replace("[simulation]", '[simulation]\ncoupling = "jacobi"'))
    proc = cli("export-ssp", jacobi, "--out", tmp_path / "j.ssp", "--build-dir", build)
    assert proc.returncode == 0 and "Jacobi" not in proc.stderr, proc.stderr


def test_a_changed_sweep_is_refused_naming_the_part_that_changed(tmp_path):
    from heli_cosim.sweep import load_sweep
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=1.0, settle_time=0.5)
    (tmp_path / "base.toml").write_text(toml_text(data))
    specs = {}
    for label, body in (("a", '[grid]\n"plant.Ma" = [1.0, 1.1]\n'), ("grid", '[grid]\n"plant.Ma" = [1.0, 1.2]\n'),
                        ("bound", 'divergence_bound = 3.0\n[grid]\n"plant.Ma" = [1.0, 1.1]\n')):
        (tmp_path / f"{label}.toml").write_text(f'name = "s"\nbase = "base.toml"\n{body}')
        specs[label] = load_sweep(tmp_path / f"{label}.toml")
    out = tmp_path / "out"
    out.mkdir()
    claim_folder(out, "sweep", "s", specs["a"].fingerprint, parts=specs["a"].parts)
    for label, part in (("grid", "grid"), ("bound", "divergence_bound")):
        with pytest.raises(InputError, match=f"its {part} changed"):
            claim_folder(out, "sweep", "s", specs[label].fingerprint, parts=specs[label].parts)


def test_an_immutable_target_is_named_not_its_temporary_file(tmp_path, scenario, build):
    import shutil
    import subprocess
    target = tmp_path / "x.ssp"
    assert cli("export-ssp", scenario, "--out", target, "--build-dir", build).returncode == 0
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(target)]).returncode != 0:
        pytest.skip("no chattr +i on this file system")
    try:
        proc = cli("export-ssp", scenario, "--out", target, "--build-dir", build)
    finally:
        subprocess.run(["chattr", "-i", str(target)])
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert f"error: Operation not permitted: {target};" in proc.stderr and ".part" not in proc.stderr, proc.stderr
    assert not list(tmp_path.glob(".*.part"))


@pytest.mark.parametrize("name", ["summary.json", "results.csv", "tracking.png"])
def test_run_never_writes_over_an_input_in_its_folder(tmp_path, scenario, build, name):
    folder = tmp_path / "f"
    folder.mkdir()
    inp = folder / name
    inp.write_text(scenario.read_text())  # a scenario file that happens to bear an output's name
    proc = cli("run", inp, "--out", folder, "--quiet", "--build-dir", build, "--force")
    refused(proc, "one of this command's inputs")
    assert inp.read_text() == scenario.read_text()


def test_sweep_and_tune_never_write_over_their_inputs(tmp_path, build):
    data = copy.deepcopy(BASE)
    data["simulation"].update(stop_time=1.0, settle_time=0.5)
    (tmp_path / "summary.md").write_text(toml_text(data))  # the base scenario, under a name the sweep writes
    (tmp_path / "runs.csv").write_text('base = "summary.md"\n[grid]\n"plant.Ma" = [1.0]\n')
    refused(cli("sweep", tmp_path / "runs.csv", "--out", tmp_path, "--build-dir", build, "--force"), "inputs")
    (tmp_path / "best.toml").write_text(toml_text(data))
    (tmp_path / "t.toml").write_text('scenarios = ["best.toml"]\n[parameters]\nk1_pitch = { low = 2.0, high = 6.0 }\n')
    refused(cli("tune", tmp_path / "t.toml", "--out", tmp_path, "--build-dir", build, "--force"), "best.toml, one of")
    assert not (tmp_path / OWNER_FILE).exists()
