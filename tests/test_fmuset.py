"""FmuSet: opens each FMU once, on first use, and hands out one master per controller."""

import json

import pytest

from helpers import SCENARIOS
from heli_cosim.errors import FmuLoadError
from heli_cosim.fmuset import FmuSet, simulate
from heli_cosim.master import RunStatus
from heli_cosim.results import summary_dict
from heli_cosim.scenario import load_scenario, parse_scenario


def short(path, **simulation):
    data = load_scenario(path).data
    data["simulation"].update(stop_time=2.0, settle_time=1.0, **simulation)
    return parse_scenario(data, str(path), path.parent)


def test_lazy_opening_cached_masters_and_wrong_models(fmus, tmp_path):
    with FmuSet(fmus) as s:
        assert s._files == {}
        m = s.master("HeliController")
        assert s.master("HeliController") is m and set(s._files) == {"HeliController", "HeliPlant"}
        assert s.master("HeliLQRI") is not m and s.master("HeliLQRI").plant_file is m.plant_file
    swapped = dict(fmus, HeliPlant=fmus["HeliController"])
    with FmuSet(swapped) as s, pytest.raises(FmuLoadError, match="expected 'HeliPlant'"):
        s.master()
    with FmuSet({}) as s, pytest.raises(FmuLoadError, match="no HeliPlant.fmu"):
        s.file("HeliPlant")


@pytest.mark.parametrize("coupling,text", [("gauss-seidel", "Gauss-Seidel"), ("jacobi", "Jacobi")],
                         ids=["gauss-seidel", "jacobi"])
def test_summary_records_the_coupling_and_status_actually_used(fmus, coupling, text):
    result = simulate(short(SCENARIOS / "paper_case2.toml", coupling=coupling), fmus)
    assert result.status is RunStatus.OK and result.complete and not result.interrupted
    summary = json.loads(json.dumps(summary_dict(result, {}, {}, 24.0)))
    assert summary["coupling"].startswith(text) and summary["status"] == "ok"


def test_a_diverging_run_has_a_typed_status(fmus):
    scenario = short(SCENARIOS / "paper_case2.toml", angle_limit=1e-4)
    result = simulate(scenario, fmus)
    assert result.status is RunStatus.DIVERGED and not result.complete and "exceeded angle_limit" in result.error
