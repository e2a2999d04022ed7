"""The build produces valid FMI 2.0 artifacts (checked with fmpy's validator)."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu


@pytest.mark.parametrize("name", ["HeliPlant", "HeliController", "HeliSignals"])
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
