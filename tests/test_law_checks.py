"""heli_cosim.law_checks: the host refuses before the run what the controller FMU's law refuses."""

import sys
from pathlib import Path

import pytest

import heli_cosim
from heli_cosim import InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.law_checks import controller_problems, law_module, law_parameters

# P with proportional rows: P Pᵀ is singular, and γ at the FMU's lower bound cannot condition it.
SINGULAR = {"Kpp_nom": 0.1, "Kpy_nom": 0.2, "Kyp_nom": 0.1, "Kyy_nom": 0.2, "gamma": 1e-12}


@pytest.fixture(scope="module")
def build_dir(fmus):
    dict(fmus.items())
    return Path(fmus["HeliPlant"]).parent


def test_the_laws_load_under_private_names_only():
    before = set(sys.modules)
    law_module.cache_clear()
    assert law_module("HeliController").LawParameters().problems() == []
    assert law_module("HeliLQRI").LQRIParameters().problems() == []
    added = set(sys.modules) - before
    assert not {"heli_nominal", "heli_nn_law", "heli_lqri_law"} & added, added


def test_a_module_an_fmu_loaded_under_the_shared_name_is_put_back():
    sentinel = type(sys)("heli_nominal")
    sys.modules["heli_nominal"] = sentinel
    try:
        law_module.cache_clear()
        law_module("HeliController")
        assert sys.modules["heli_nominal"] is sentinel
    finally:
        sys.modules.pop("heli_nominal", None)


def test_the_host_gives_the_laws_own_messages(fmus):
    law = law_module("HeliController")
    own = law.LawParameters(gamma=1e-12, nominal=law.NominalModel(Kpp=0.1, Kpy=0.2, Kyp=0.1, Kyy=0.2)).problems()
    with FmuFile(fmus["HeliController"]) as f:
        assert controller_problems("HeliController", SINGULAR, f) == own and "numerically singular" in own[0]
        assert controller_problems("HeliController", {}, f) == []  # the FMU's own defaults are valid
    with FmuFile(fmus["HeliLQRI"]) as f:
        problems = controller_problems("HeliLQRI", {k: v for k, v in SINGULAR.items() if k != "gamma"}, f)
    assert len(problems) == 1 and "singular" in problems[0]
    assert law_parameters("HeliController", {"gamma": 0.5, "Jp_nom": 2.0}).gamma == 0.5


@pytest.mark.parametrize("fmi", [2, 3], ids=["fmi2", "fmi3"])
def test_a_design_the_law_refuses_is_bad_input_before_the_run(build_dir, fmus3, fmi):
    scenario = heli_cosim.derive(heli_cosim.load_scenario("paper_case2"), controller=SINGULAR,
                                 simulation={"stop_time": 1.0, "settle_time": 0.5})
    with pytest.raises(InputError) as info:
        heli_cosim.run(scenario, build_dir=build_dir, fmi=fmi)
    assert len(info.value.problems) == 1
    assert info.value.problems[0].endswith(law_parameters("HeliController", {
        "gamma": 1e-12, "Kpp_nom": 0.1, "Kpy_nom": 0.2, "Kyp_nom": 0.1, "Kyy_nom": 0.2}).problems()[0])
    assert ": controller: gamma = 1e-12 with the nominal P leaves" in info.value.problems[0]
