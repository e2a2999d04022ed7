"""What an importer gets without setting anything: both controller FMUs'
defaults, on their plant's defaults, with the paper's references and
disturbance, track within the claim and the voltage bound."""

import math

import numpy as np
import pytest

from helpers import SCENARIOS
from heli_cosim.fmuset import FmuSet
from heli_cosim.metrics import compute_metrics
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_cosim.verdict import verdict


@pytest.fixture(scope="module")
def default_runs(fmus):
    base = load_scenario(SCENARIOS / "paper_references.toml")
    assert not base.controller and not base.plant  # nothing set: the FMUs' defaults
    out = {}
    with FmuSet(fmus) as s:
        for controller in ("HeliController", "HeliLQRI"):
            data = dict(base.data, controller_fmu=controller)
            scenario = parse_scenario(data, str(base.source), base.source.parent)
            out[controller] = s.master(controller).run(scenario)
    return out


@pytest.mark.parametrize("controller", ["HeliController", "HeliLQRI"])
def test_defaults_track_within_the_claim_and_the_bound(default_runs, controller):
    result = default_runs[controller]
    m = compute_metrics(result.data, result.scenario.settle_time)
    assert result.complete
    for axis in ("pitch", "yaw"):
        assert math.degrees(m[axis]["rms_error"]) <= 0.01, (axis, m[axis])
    assert max(np.abs(result.data["Vp"]).max(), np.abs(result.data["Vy"]).max()) <= 24.0
    assert verdict(result, m, 24.0).kind == "tracks"


def test_the_printed_case_1_is_judged_wound_up(paper_runs):
    result = paper_runs["paper_case1"]
    m = compute_metrics(result.data, result.scenario.settle_time)
    v = verdict(result, m, 24.0)
    assert v.kind == "wound_up" and "docs/reproduction.md" in v.text and "24 V" in v.text
    v2 = verdict(paper_runs["paper_case2"], compute_metrics(paper_runs["paper_case2"].data, 10.0), 24.0)
    assert v2.kind == "tracks" and v2.text.startswith("tracks: RMS error 1.58° pitch")
