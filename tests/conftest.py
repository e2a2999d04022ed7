"""Shared fixtures: the real FMUs, built once per test session into a
temporary folder with the project's own build code."""

import os
import sys
from collections.abc import Mapping
from pathlib import Path

import pytest
from hypothesis import Phase, settings

from helpers import LAW_PATHS, SCENARIOS

# tools/mutate runs the tests once per mutant: a failure is all it needs, not the smallest example.
settings.register_profile("mutation", phases=(Phase.explicit, Phase.reuse, Phase.generate), print_blob=False)
if os.environ.get("HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["HYPOTHESIS_PROFILE"])

for _path in LAW_PATHS:  # the laws' modules, importable by the tests as the FMUs import them
    sys.path.insert(0, str(_path))


class _SessionBuild(Mapping):
    """{FMU name: path}, each FMU built by the project's build code into one folder the first time
    it is asked for, so that a session that uses only the plant does not build the controllers
    (tools/mutate.py runs the plant's tests once per mutant).  Iterating over the paths builds all."""

    def __init__(self, folder: Path):
        from heli_cosim.build import BUILDERS
        from heli_cosim.names import FMU_NAMES
        self.folder = folder
        self._names = FMU_NAMES
        self._builders = BUILDERS
        self._paths = {}

    def __getitem__(self, name):
        if name not in self._paths:
            self._paths[name] = self._builders[name](self.folder)  # KeyError for an unknown name
        return self._paths[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)

    def values(self):
        return [self[name] for name in self._names]

    def items(self):
        return [(name, self[name]) for name in self._names]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Paths of the freshly built FMI 2.0 FMUs (names.FMU_NAMES: the plant, the signals, both controllers
    and their C twins), by name."""
    return _SessionBuild(tmp_path_factory.mktemp("build"))


@pytest.fixture(scope="session")
def fmus3(fmus):
    """Paths of their FMI 3.0 twins, built into the same build folder's fmi3/."""
    from heli_cosim.build import build_all
    return build_all(next(iter(fmus.values())).parent, fmi=3)


@pytest.fixture()
def version_fmus(request, version):
    """The FMU paths of the test's FMI ``version`` (2 or 3; a test parametrises ``version``), by name:
    ``fmus`` for FMI 2.0, still built one by one as asked for, and ``fmus3`` only for FMI 3.0."""
    return request.getfixturevalue("fmus" if version == 2 else "fmus3")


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
