"""Shared fixtures: the real FMUs, built once per test session into a
temporary folder with the project's own build code."""

import sys

import pytest

from helpers import LAW_PATHS, SCENARIOS

for _path in LAW_PATHS:  # the laws' modules, importable by the tests as the FMUs import them
    sys.path.insert(0, str(_path))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Paths of the freshly built FMI 2.0 FMUs ({model name: path})."""
    from heli_cosim.build import build_all
    return build_all(tmp_path_factory.mktemp("build"), fmi=2)


@pytest.fixture(scope="session")
def fmus3(fmus):
    """Paths of their FMI 3.0 twins, built into the same build folder's fmi3/."""
    from heli_cosim.build import build_all
    return build_all(next(iter(fmus.values())).parent, fmi=3)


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
