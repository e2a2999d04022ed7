"""The build produces valid FMI 2.0 artifacts (checked with fmpy's validator)."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from heli_cosim.names import FMU_NAMES


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_finds_no_problems(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


def test_plant_is_a_source_fmu_with_a_binary(fmus):
    md = read_model_description(str(fmus["HeliPlant"]))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool
    with zipfile.ZipFile(fmus["HeliPlant"]) as zf:
        names = set(zf.namelist())
    for f in md.buildConfigurations[0].sourceFileSets[0].sourceFiles:
        assert f"sources/{f}" in names
    assert "sources/fmi2Functions.h" in names and "binaries/linux64/HeliPlant.so" in names


def test_plant_sources_recompile_from_the_fmu_alone(fmus, tmp_path):
    from fmpy import extract
    from fmpy.build import build_platform_binary
    extract(str(fmus["HeliPlant"]), unzipdir=str(tmp_path / "x"))
    (tmp_path / "x" / "binaries" / "linux64" / "HeliPlant.so").unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(str(tmp_path / "x"), str(tmp_path / "cmake"))
    assert (tmp_path / "x" / "binaries" / "linux64" / "HeliPlant.so").is_file()


def test_controller_state_flags(fmus):
    md = read_model_description(str(fmus["HeliController"]))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.modelIdentifier == "HeliController"


def _read_only(folder, command):
    """``command`` (argv) run with ``folder`` mounted read-only (a private mount namespace)."""
    import shlex
    import subprocess
    import sys
    from helpers import ROOT
    script = f"mount --bind -o ro {shlex.quote(str(folder))} {shlex.quote(str(folder))} && exec " + \
        " ".join(shlex.quote(str(a)) for a in [sys.executable, "-m", "heli_cosim.cli", *command])
    return subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


@pytest.mark.skipif(__import__("os").geteuid() != 0, reason="a read-only bind mount needs root (CI runs as root)")
def test_a_read_only_build_folder_with_current_fmus_runs(fmus, tmp_path):
    """Only a build needs write access: current FMUs in a read-only folder are used as they are;
    a build that is needed there is refused naming the folder and why it must be built."""
    import shutil
    from helpers import SCENARIOS
    build = tmp_path / "build"
    shutil.copytree(next(iter(fmus.values())).parent, build)
    short = tmp_path / "short.toml"
    short.write_text((SCENARIOS / "paper_case2.toml").read_text().replace("stop_time = 40.0", "stop_time = 1.0")
                     .replace("settle_time = 10.0", "settle_time = 0.5"))
    out = tmp_path / "out"
    proc = _read_only(build, ["run", short, "--out", out, "--quiet", "--no-plot", "--build-dir", build])
    assert proc.returncode == 0, proc.stderr
    assert (out / "results.csv").is_file() and "building" not in proc.stderr
    (build / "HeliLQRI.fmu").unlink()
    proc = _read_only(build, ["run", short, "--out", out, "--quiet", "--no-plot", "--build-dir", build])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert f"--build-dir {build}: cannot write there" in proc.stderr and "HeliLQRI missing" in proc.stderr


def test_a_build_that_is_needed_says_so_first(tmp_path):
    from helpers import SCENARIOS, cli
    short = tmp_path / "short.toml"
    short.write_text((SCENARIOS / "paper_case2.toml").read_text().replace("stop_time = 40.0", "stop_time = 0.5")
                     .replace("settle_time = 10.0", "settle_time = 0.2"))
    proc = cli("run", short, "--out", tmp_path / "out", "--quiet", "--no-plot", "--build-dir", tmp_path / "b")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.startswith(f"building the FMI 2.0 FMUs into {tmp_path / 'b'}"), proc.stderr
