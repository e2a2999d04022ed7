"""Shared fixtures: the real FMUs, built once per test session into a
temporary folder with the project's own build code."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
# The law module is a plain module inside fmu_src/ (it ships inside the FMU).
sys.path.insert(0, str(ROOT / "fmu_src" / "controller"))
sys.path.insert(0, str(ROOT / "fmu_src" / "lqri"))
sys.path.insert(0, str(ROOT / "fmu_src" / "common"))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Paths of freshly built HeliController.fmu and HeliPlant.fmu."""
    from heli_cosim.build import build_all
    return build_all(tmp_path_factory.mktemp("build"))


@pytest.fixture(scope="session")
def plant_file(fmus):
    from heli_cosim.fmu import FmuFile
    f = FmuFile(fmus["HeliPlant"], "HeliPlant")
    yield f
    f.close()


@pytest.fixture(scope="session")
def controller_file(fmus):
    from heli_cosim.fmu import FmuFile
    f = FmuFile(fmus["HeliController"], "HeliController")
    yield f
    f.close()


@pytest.fixture(scope="session")
def paper_runs(controller_file, plant_file):
    """Both paper cases, run once per session: {"paper_case1": RunResult, ...}."""
    from heli_cosim.master import Master
    from heli_cosim.scenario import load_scenario
    out = {}
    with Master(controller_file, plant_file) as master:
        for name in ("paper_case1", "paper_case2"):
            out[name] = master.run(load_scenario(SCENARIOS / f"{name}.toml"))
    return out
