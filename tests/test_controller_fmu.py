"""HeliController.fmu (pythonfmu) through real FMI calls with fmpy."""

import math
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from heli_nn_law import AdaptiveNNLaw, LawParameters
from heli_cosim.master import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS


def start(controller_file, params=None, name="ctrl"):
    inst = controller_file.instantiate(name)
    inst.call("setupExperiment", startTime=0.0)
    if params:
        inst.set(params)
    inst.call("enterInitializationMode")
    inst.call("exitInitializationMode")
    return inst


def sample_inputs(n):
    rng = np.random.default_rng(11)
    t = np.arange(n) * 1e-3
    return np.column_stack([rng.normal(0, 0.1, n), rng.normal(0, 0.3, n), rng.normal(0, 0.5, n),
                            rng.normal(0, 0.5, n), 0.17 * np.sin(t), 0.44 * np.sin(t),
                            0.17 * np.cos(t), 0.44 * np.cos(t), -0.17 * np.sin(t), -0.44 * np.sin(t)])


def drive(inst, inputs, t0=0.0):
    vr_in = inst.file.vr(CONTROLLER_INPUTS)
    vr_out = inst.file.vr(CONTROLLER_OUTPUTS)
    rows = []
    for k, x in enumerate(inputs):
        inst.fmu.setReal(vr_in, list(x))
        inst.fmu.doStep(t0 + k * 1e-3, 1e-3)
        rows.append(inst.fmu.getReal(vr_out))
    return np.array(rows)


@pytest.mark.parametrize("params", [{}, {"use_observer": False}, {"nn_nodes": 7, "nn_seed": 3, "gamma": 0.05}],
                         ids=["defaults", "no observer", "other NN"])
def test_fmu_is_the_law_bit_for_bit(controller_file, params):
    inputs = sample_inputs(300)
    inst = start(controller_file, params)
    try:
        got = drive(inst, inputs)
    finally:
        inst.free()
    law = AdaptiveNNLaw(LawParameters(**params))
    expected = np.array([law.step(*x, 1e-3) for x in inputs])
    assert np.array_equal(got, expected)


def test_defaults_are_the_tuned_design_and_the_paper_case_is_explicit(controller_file):
    import tomllib
    from helpers import SCENARIOS
    from heli_nn_law import PRINTED
    from heli_cosim.tune import load_tune
    v = controller_file.variables
    law = LawParameters()
    for name in PRINTED:
        assert float(v[name].start) == getattr(law, name), name
    tuned = [k for x in load_tune(SCENARIOS / "tuning" / "nn_rig.toml").parameters for k in x.keys]
    for name in tuned:
        assert "nn_rig.toml" in v[name].description and float(v[name].start) != PRINTED[name], name
    nominal = dict(Jp_nom=0.0215, Jy_nom=0.0237, Ma_nom=1.075, Dp_nom=0.0071, Dy_nom=0.022, la_nom=0.002,
                   Kpp_nom=0.0011, Kpy_nom=0.0021, Kyp_nom=-0.0027, Kyy_nom=0.0022, g_nom=9.81)
    for name, value in nominal.items():
        assert float(v[name].start) == pytest.approx(value), name
    assert v["use_observer"].start in (True, "true")
    # the paper's printed values stay explicit in its two cases
    for case in ("paper_case1", "paper_case2"):
        controller = tomllib.loads((SCENARIOS / f"{case}.toml").read_text())["controller"]
        assert {k: controller[k] for k in PRINTED} == PRINTED


def test_interface_has_units_and_descriptions(controller_file, plant_file):
    for f in (controller_file, plant_file):
        for var in f.variables.values():
            assert var.description, var.name
    for name in ("theta", "Vp", "e_pitch", "xi_hat_yaw", "k1_pitch", "Jp_nom", "S_max"):
        assert controller_file.variables[name].unit, name
    assert controller_file.variables["nn_nodes"].min == 1
    assert controller_file.variables["gamma"].min > 0


def test_ships_its_requirements(fmus):
    with zipfile.ZipFile(fmus["HeliController"]) as zf:
        names = zf.namelist()
        assert "resources/requirements.txt" in names and "resources/heli_nn_law.py" in names
        assert "numpy" in zf.read("resources/requirements.txt").decode()


def test_bad_parameter_refuses_first_step_without_crashing(controller_file):
    inst = controller_file.instantiate("bad", logging_on=True)
    try:
        inst.call("setupExperiment", startTime=0.0)
        inst.set({"nn_nodes": 0, "k2_yaw": -1.0})
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")  # logged, not fatal
        with pytest.raises(FMICallException) as info:
            inst.fmu.doStep(0.0, 1e-3)
        assert info.value.status == 2  # fmi2Discard
        text = inst.last_messages(5)
        assert "nn_nodes" in text and "k2_yaw" in text
    finally:
        inst.free()


def test_nan_measurement_is_refused_and_state_kept(controller_file):
    inputs = sample_inputs(40)
    clean = start(controller_file, name="clean")
    faulty = start(controller_file, name="faulty")
    try:
        expected = drive(clean, inputs)
        first = drive(faulty, inputs[:20])
        bad = inputs[20].copy()
        bad[2] = math.nan
        faulty.fmu.setReal(faulty.file.vr(CONTROLLER_INPUTS), list(bad))
        with pytest.raises(FMICallException) as info:
            faulty.fmu.doStep(0.02, 1e-3)
        assert info.value.status == 2
        assert "theta_dot" in faulty.last_messages() and "0.02" in faulty.last_messages()
        rest = drive(faulty, inputs[20:], t0=0.02)
        assert np.array_equal(np.vstack([first, rest]), expected)
    finally:
        clean.free()
        faulty.free()


def test_reset_reproduces_and_state_restores(controller_file):
    inputs = sample_inputs(200)
    inst = start(controller_file, {"nn_nodes": 10})
    try:
        first = drive(inst, inputs)
        inst.fmu.reset()
        inst.call("setupExperiment", startTime=0.0)
        inst.set({"nn_nodes": 10})
        inst.call("enterInitializationMode")
        inst.call("exitInitializationMode")
        head = drive(inst, inputs[:100])
        state = inst.fmu.getFMUstate()
        blob = inst.fmu.serializeFMUstate(state)
        tail = drive(inst, inputs[100:], t0=0.1)
        assert np.array_equal(np.vstack([head, tail]), first)
        inst.fmu.setFMUstate(state)
        assert np.array_equal(drive(inst, inputs[100:], t0=0.1), tail)
        restored = inst.fmu.deSerializeFMUstate(blob)
        inst.fmu.setFMUstate(restored)
        assert np.array_equal(drive(inst, inputs[100:], t0=0.1), tail)
    finally:
        inst.free()
