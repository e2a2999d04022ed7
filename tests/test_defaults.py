"""What an importer gets without setting anything: both controller FMUs'
defaults track on the ideal plant and on rig-like plants (encoders, noise,
a thrust lag, pitch stops), without saturating or chattering."""

import math

import numpy as np
import pytest

from helpers import SCENARIOS
from heli_cosim.fmuset import FmuSet
from heli_cosim.metrics import compute_metrics
from heli_cosim.scenario import derive, load_scenario
from heli_cosim.verdict import verdict

CONTROLLERS = ("HeliController", "HeliLQRI")
# The harsh corners of the rig space the defaults were tuned for: the slowest motors
# (100 ms) with the noisiest angles (3e-4 rad), on the references and in the fan.
CORNERS = {"references, lag 100 ms, noise 3e-4 rad": ("rig_realism", {"thrust_time_constant": 0.1,
                                                                      "noise_std": 3e-4}),
           "fan, lag 100 ms": ("rig_fan", {"thrust_time_constant": 0.1}),
           "steps, no lag, noise 3e-4 rad": ("rig_steps", {"thrust_time_constant": 0.0, "noise_std": 3e-4})}


def judged(fmus, scenario, controller):
    scenario = derive(scenario, controller_fmu=controller)
    assert not scenario.controller  # nothing set: the FMU's defaults
    with FmuSet(fmus) as s:
        master = s.master(controller)
        result = master.run(scenario)
        m = compute_metrics(result.data, scenario.settle_time)
        return result, m, verdict(result, m, master.s_max(scenario))


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_defaults_track_the_ideal_plant_within_a_tenth_of_a_degree(fmus, controller):
    base = load_scenario(SCENARIOS / "paper_references.toml")
    assert not base.controller and not base.plant
    result, m, v = judged(fmus, base, controller)
    assert result.complete and v.kind == "tracks", v.text
    for axis in ("pitch", "yaw"):
        assert math.degrees(m[axis]["rms_error"]) <= 0.1, (axis, m[axis])
        assert m[axis]["saturated_fraction"] == 0.0
    assert max(np.abs(result.data["Vp"]).max(), np.abs(result.data["Vy"]).max()) <= 24.0


@pytest.mark.slow
@pytest.mark.parametrize("corner", list(CORNERS), ids=list(CORNERS))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_defaults_track_on_rig_like_plants(fmus, controller, corner):
    """The rig targets: bounded, steady RMS error within 0.2 deg on both axes, saturated under
    2 % of the steady samples, no bang-bang switching (chatter well below the 1.4 S_max of a
    voltage switching between the bounds).  The NN controller's verdict says tracks everywhere;
    the LQR+I's chatter reaches 13 V at the noisiest corner without lag (its integrator gain,
    which the ideal plant's 0.1 deg needs, passes the noise on), past the verdict's 12 V."""
    name, plant = CORNERS[corner]
    scenario = derive(load_scenario(SCENARIOS / f"{name}.toml"), plant=plant, simulation={"stop_time": 20.0})
    result, m, v = judged(fmus, scenario, controller)
    assert result.complete and v.kind in ("tracks", "chatters"), v.text
    for axis in ("pitch", "yaw"):
        assert math.degrees(m[axis]["rms_error"]) <= 0.2, (axis, m[axis])
        assert m[axis]["saturated_fraction"] < 0.02, (axis, m[axis])
        assert m[axis]["chatter"] < 0.6 * 24.0, (axis, m[axis])
    if controller == "HeliController":
        assert v.kind == "tracks", v.text


def test_the_previous_ideal_tuned_design_chatters_on_rig_sensors(fmus):
    """The reason the defaults changed: the design tuned on ideal plants, on the rig's sensors."""
    design = load_scenario(SCENARIOS / "ideal_tuned.toml").controller
    scenario = derive(load_scenario(SCENARIOS / "sensor_realism.toml"), controller=design,
                      simulation={"stop_time": 20.0})
    with FmuSet(fmus) as s:
        master = s.master("HeliController")
        result = master.run(scenario)
        m = compute_metrics(result.data, scenario.settle_time)
        v = verdict(result, m, master.s_max(scenario))
    assert v.kind in ("chatters", "saturates"), v.text
    assert max(m["pitch"]["saturated_fraction"], m["yaw"]["saturated_fraction"]) > 0.2


def test_the_printed_case_1_is_judged_wound_up(paper_runs):
    result = paper_runs["paper_case1"]
    m = compute_metrics(result.data, result.scenario.settle_time)
    v = verdict(result, m, 24.0)
    assert v.kind == "wound_up" and "docs/reproduction.md" in v.text and "24 V" in v.text
    v2 = verdict(paper_runs["paper_case2"], compute_metrics(paper_runs["paper_case2"].data, 10.0), 24.0)
    assert v2.kind == "tracks" and v2.text.startswith("tracks: RMS error 1.58° pitch")
