"""The C twins of the controllers (HeliControllerC, HeliLQRIC) against their
Python twins (HeliController, HeliLQRI): one interface, one law.

Back to back, as model-in-the-loop against software-in-the-loop: the same
variables; numpy's centre draw reproduced; every shipped scenario in closed
loop with the C plant; random parameters, states, inputs and step sizes; the
same refusals in the same words at the same call; the FMU state; both FMI
versions.
"""

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from helpers import ROOT, SCENARIOS
from heli_cosim.errors import CosimError
from heli_cosim.fmu import FmuFile
from heli_cosim.fmuset import FmuSet
from heli_cosim.names import C_TWINS, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, FMU_NAMES, twin_of
from heli_cosim.scenario import derive, load_scenario

from heli_nn_law import NN_MAX_NODES

PAIRS = tuple(C_TWINS.items())  # (Python twin, C twin)
SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
C_LAWS = ROOT / "fmu_src" / "c_laws"
# paper_case1 as printed winds up (u to 1e6 V, the angles spin): the loop amplifies the last
# bits, so past this time the twins are held to the signals' size instead (see the test).
WINDUP_FROM = {"paper_case1": 25.0}


@pytest.fixture(scope="module")
def paths(fmus, fmus3):
    dirs = {2: Path(fmus["HeliPlant"]).parent, 3: Path(fmus3["HeliPlant"]).parent}
    return {v: {n: d / f"{n}.fmu" for n in FMU_NAMES} for v, d in dirs.items()}


@pytest.fixture(scope="module")
def fmu_sets(paths):
    sets = {v: FmuSet(p, v) for v, p in paths.items()}
    yield sets
    for s in sets.values():
        s.close()


# -- one table ------------------------------------------------------------------

def _start(v):
    """A declared start as a value: "0" and "0.0" are one number, "true" and "1" one Boolean."""
    if v.start is None:
        return None
    return str(v.start).lower() in ("true", "1") if v.type == "Boolean" else float(v.start)


def _variables(path: Path, version: int):
    f = FmuFile(path, None, version)
    try:
        return {n: (v.valueReference, v.causality, v.variability, v.type, _start(v), v.unit or "", v.min, v.max,
                    v.description) for n, v in f.variables.items() if n != "time"}
    finally:
        f.close()


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("python,c", PAIRS, ids=[c for _, c in PAIRS])
def test_a_c_twin_declares_its_python_twins_variables(paths, python, c, version):
    ours, theirs = _variables(paths[version][c], version), _variables(paths[version][python], version)
    assert list(ours) == list(theirs)  # same names in the same order
    for name in theirs:
        assert ours[name] == theirs[name], name


def test_the_c_twins_table_is_generated_from_the_python_interface(tmp_path):
    """A new parameter in the Python interface reaches the C table: there is no second copy to forget."""
    from heli_cosim.interface_table import python_interface, variables_header
    from heli_cosim.paths import SOURCE_ROOT
    interface = python_interface(SOURCE_ROOT, "controller", "heli_controller_interface", "NNController")
    header = variables_header(interface, "HeliControllerC")
    names = [v.name for v in interface.variables]
    assert names[:10] == list(CONTROLLER_INPUTS) and names[10:20] == list(CONTROLLER_OUTPUTS)
    assert "X(nn_nodes, PARAMETER, INTEGER, 32, \"\", \"1\", \"1024\"" in header
    assert "X(use_observer, PARAMETER, BOOLEAN, 1," in header


# -- numpy's centre draw in C -------------------------------------------------------

@pytest.fixture(scope="module")
def draw_program(tmp_path_factory):
    folder = tmp_path_factory.mktemp("draw")
    source = folder / "draw.c"
    source.write_text('#include <stdio.h>\n#include <stdlib.h>\n#include "heli_nn_law.h"\n'
                      "static double c[NN_MAX_NODES][NN_INPUTS];\n"
                      "int main(int argc, char **argv) {\n"
                      "    for (int k = 2; k < argc; k++) {\n"
                      "        rbf_centres(atoi(argv[1]), (uint32_t)strtoul(argv[k], NULL, 10), c);\n"
                      "        for (int j = 0; j < atoi(argv[1]); j++)\n"
                      '            for (int i = 0; i < NN_INPUTS; i++) printf("%a\\n", c[j][i]);\n'
                      "    }\n    return 0;\n}\n")
    program = folder / "draw"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", f"-I{C_LAWS}", str(source),
                    str(C_LAWS / "heli_nn_law.c"), str(C_LAWS / "controller_common.c"), "-lm", "-o", str(program)],
                   check=True)
    return program


def _draw(program, nodes, seeds):
    out = subprocess.run([str(program), str(nodes), *map(str, seeds)], capture_output=True, text=True, check=True)
    return np.array([float.fromhex(x) for x in out.stdout.split()]).reshape(len(seeds), nodes, 10)


@pytest.mark.parametrize("nodes", (1, 7, 32, NN_MAX_NODES))
def test_the_c_centres_are_numpys_draw_for_every_seed(draw_program, nodes):
    rng = np.random.default_rng(2026)
    seeds = [0, 1, 2, 2**31 - 1, 2**31 - 2, 65535, 65536] + [int(s) for s in rng.integers(0, 2**31, 60)]
    got = _draw(draw_program, nodes, seeds)
    for seed, centres in zip(seeds, got):
        expected = np.random.Generator(np.random.PCG64(seed)).uniform(-1.0, 1.0, size=(nodes, 10))
        assert np.array_equal(centres, expected), seed  # bit for bit


def test_different_seeds_draw_different_centres(draw_program):
    a, b = _draw(draw_program, 4, [5, 6])
    assert not np.any(a == b)


# -- every shipped scenario, closed loop --------------------------------------------

def _run_both(fmu_sets, name: str, version: int):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    runs = {}
    for impl in ("python", "c"):
        s = derive(scenario, controller_fmu=twin_of(scenario.controller_fmu, impl),
                   simulation={"fmi_version": version})
        runs[impl] = fmu_sets[version].master(s.controller_fmu).run(s)
    return runs["python"], runs["c"]


def _worst(a, b, columns):
    return max((float(np.max(np.abs(a[n] - b[n]))), n) for n in columns)


@pytest.mark.slow
@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs_alike_on_both_twins(fmu_sets, name, version):
    py, c = _run_both(fmu_sets, name, version)
    assert py.status == c.status and len(py.data) == len(c.data) > 100
    columns = [n for n in py.data.dtype.names if n != "time"]
    np.testing.assert_array_equal(py.data["time"], c.data["time"])
    until = WINDUP_FROM.get(name, math.inf)
    early = py.data["time"] < until
    diff, column = _worst(py.data[early], c.data[early], columns)
    assert diff <= 1e-9, f"{column} differs by {diff:.3g} (SI units)"
    if not early.all():  # wound up: within 1e-10 of the loop's largest signal, the unsaturated u
        size = max(1.0, *(float(np.max(np.abs(py.data[n]))) for n in ("u_pitch", "u_yaw")))
        late_diff, column = _worst(py.data[~early], c.data[~early], columns)
        assert late_diff <= 1e-10 * size, f"{column} differs by {late_diff:.3g} after {until} s"


def test_the_default_run_is_within_1e_9_on_both_twins(fmu_sets):
    """The README's scenario on FMI 2.0, in the quick set: every recorded value within 1e-9."""
    py, c = _run_both(fmu_sets, "paper_references", 2)
    diff, column = _worst(py.data, c.data, [n for n in py.data.dtype.names])
    assert diff <= 1e-9, column


def test_the_lqri_twins_are_bit_identical(fmu_sets):
    """The LQR+I twins design their gain by the same arithmetic in the same order: every bit alike."""
    py, c = _run_both(fmu_sets, "ideal_tuned_lqri", 2)
    for n in py.data.dtype.names:
        np.testing.assert_array_equal(py.data[n], c.data[n], err_msg=n)


# -- random parameters, states, inputs and step sizes ---------------------------------

def _pair(paths, python, version):
    files = [FmuFile(paths[version][name], name, version) for name in (python, C_TWINS[python])]
    return files, [f.instantiate() for f in files]


def _initialise(instances, params):
    for inst in instances:
        inst.setup_experiment(0.0)
        inst.set(params)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()


def _close(files, instances):
    for inst in instances:
        inst.free()
    for f in files:
        f.close()


NN_PARAMETERS = st.fixed_dictionaries({
    "k1_pitch": st.floats(0.5, 30), "k1_yaw": st.floats(0.5, 30), "k2_pitch": st.floats(0.5, 30),
    "k2_yaw": st.floats(0.5, 30), "gamma": st.floats(1e-3, 1.0), "F_pitch": st.floats(1, 30),
    "F_yaw": st.floats(1, 30), "Gamma_w": st.floats(0.1, 500), "sigma_1": st.floats(1e-4, 0.5),
    "S_max": st.floats(5, 30), "nn_width": st.floats(0.5, 5), "nn_nodes": st.integers(1, 64),
    "nn_seed": st.integers(0, 2**31 - 1), "use_observer": st.booleans(), "use_nn": st.booleans(),
    "Jp_nom": st.floats(0.01, 0.05), "Kpp_nom": st.floats(5e-4, 0.3), "la_nom": st.floats(0.0, 0.2)})
LQRI_PARAMETERS = st.fixed_dictionaries({
    "q_angle": st.floats(0.1, 1e6), "q_rate": st.floats(1e-5, 10), "q_int": st.floats(1.0, 1e8),
    "r": st.floats(1e-5, 1e-1), "S_max": st.floats(5, 30), "Jy_nom": st.floats(0.01, 0.05),
    "Kyy_nom": st.floats(5e-4, 0.3), "Dp_nom": st.floats(0.0, 0.8)})
STATES = st.lists(st.floats(-1.5, 1.5), min_size=10, max_size=10)


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("python,strategy", [("HeliController", NN_PARAMETERS), ("HeliLQRI", LQRI_PARAMETERS)],
                         ids=["nn", "lqri"])
def test_random_parameters_states_inputs_and_steps(paths, python, strategy, version):
    @settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
    @given(params=strategy, steps=st.lists(st.tuples(st.floats(1e-4, 0.02), STATES), min_size=1, max_size=40))
    def check(params, steps):
        files, (py, c) = _pair(paths, python, version)
        try:
            _initialise((py, c), params)
            t = 0.0
            for h, inputs in steps:
                values = dict(zip(CONTROLLER_INPUTS, inputs))
                for inst in (py, c):
                    inst.set(values)
                    inst.do_step(t, h)
                t += h
                a, b = py.get_real(CONTROLLER_OUTPUTS), c.get_real(CONTROLLER_OUTPUTS)
                np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)
        finally:
            _close(files, (py, c))
    check()


# -- refusals ----------------------------------------------------------------------------

BAD = [
    ("HeliController", {"k1_pitch": 0.0}),
    ("HeliController", {"gamma": 1e-12, "Kpp_nom": 0.0, "Kpy_nom": 0.0, "Kyp_nom": 1.0}),  # P P^T + gamma I singular
    ("HeliController", {"nn_width": -2.5, "S_max": 1e-13, "Dy_nom": -1.0}),  # three problems, one message
    ("HeliController", {"nn_seed": -4}),
    ("HeliController", {"Jp_nom": float("inf")}),
    ("HeliLQRI", {"q_rate": -1.0}),
    ("HeliLQRI", {"Kpp_nom": 0.0, "Kpy_nom": 0.0}),  # P(0) singular
    ("HeliLQRI", {"r": float("nan"), "g_nom": 0.0}),
]


def _refusal(inst):
    """What an instance logs at initialisation and at the first step, and the step's status."""
    inst.exit_initialization_mode()
    at_init = [text for _, text in inst.messages]
    inst.messages.clear()
    with pytest.raises(CosimError):
        inst.do_step(0.0, 0.001)
    return at_init, [(status, text) for status, text in inst.messages]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("python,params", BAD, ids=[f"{p}-{'-'.join(v)}" for p, v in BAD])
def test_a_bad_parameter_is_refused_alike_at_the_same_call(paths, python, params, version):
    files, instances = _pair(paths, python, version)
    try:
        results = []
        for inst in instances:
            inst.setup_experiment(0.0)
            inst.set(params)
            inst.enter_initialization_mode()
            results.append(_refusal(inst))
        (py_init, py_step), (c_init, c_step) = results
        assert py_init and py_init[-1].startswith("invalid parameter: ")
        assert c_init[-1:] == py_init[-1:]
        assert c_step[-1:] == py_step[-1:] and py_step[-1][0] == 3  # logged as an error; the step Discarded
        assert py_step[-1][1] == py_init[-1] + "; state unchanged"
    finally:
        _close(files, instances)


@pytest.mark.parametrize("python", list(C_TWINS))
def test_a_step_too_long_or_inputs_too_large_are_refused_alike(paths, python):
    files, instances = _pair(paths, python, 2)
    try:
        _initialise(instances, {})
        logged = []
        for inst in instances:
            with pytest.raises(CosimError):
                inst.do_step(0.0, 1.5)
            inst.set({"theta_ref": 2e6})
            with pytest.raises(CosimError):
                inst.do_step(0.0, 0.001)
            logged.append([text for _, text in inst.messages][-2:])
        assert logged[0] == logged[1]
        assert logged[1][0].startswith("communication step size 1.5 s refused")
        assert logged[1][1].startswith("input theta_ref at t = 0 s is not finite or beyond 1e+06")
    finally:
        _close(files, instances)


# -- FMU state ---------------------------------------------------------------------------

def _steps(inst, n, t0=0.0, h=0.001):
    out = []
    for k in range(n):
        t = t0 + k * h
        inst.set({"theta": 0.1 * math.sin(t), "phi": 0.2 * math.cos(t), "theta_dot": 0.05, "phi_dot": -0.04,
                  "theta_ref": 0.17 * math.sin(t), "phi_ref": 0.43 * math.sin(t)})
        inst.do_step(t, h)
        out.append(inst.get_real(CONTROLLER_OUTPUTS))
    return np.array(out)


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("c", list(C_TWINS.values()))
def test_a_c_twins_state_restores_weights_observer_and_integrators(paths, c, version):
    f = FmuFile(paths[version][c], c, version)
    inst, other = f.instantiate(), f.instantiate("other")
    try:
        _initialise((inst, other), {})
        _steps(inst, 37)  # 37 samples: weights, observer and integrators all away from their start
        state = inst.get_state()
        blob = inst.serialize_state(state)
        ahead = _steps(inst, 50, t0=0.037)
        inst.set_state(state)  # back, in the same instance
        np.testing.assert_array_equal(_steps(inst, 50, t0=0.037), ahead)
        copy = other.deserialize_state(blob)  # into another instance, through bytes
        other.set_state(copy)
        np.testing.assert_array_equal(_steps(other, 50, t0=0.037), ahead)
        other.free_state(copy)
        inst.free_state(state)
    finally:
        inst.free()
        other.free()
        f.close()


@pytest.mark.parametrize("python", list(C_TWINS))
def test_a_state_of_one_twin_is_refused_by_the_other(paths, python):
    """The formats are not one: the C twin's state is a byte copy, the Python twin's JSON; each refuses the other's."""
    files, (py, c) = _pair(paths, python, 2)
    try:
        _initialise((py, c), {})
        _steps(py, 3)
        _steps(c, 3)
        py_blob = py.serialize_state(py.get_state())
        c_blob = c.serialize_state(c.get_state())
        with pytest.raises(CosimError, match="not a HeliControllerC state|not a HeliLQRIC state|bytes given"):
            c.deserialize_state(py_blob)
        with pytest.raises(CosimError):
            py.set_state(py.deserialize_state(c_blob))
    finally:
        _close(files, (py, c))
