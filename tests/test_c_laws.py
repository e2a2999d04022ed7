"""The C laws (fmu_src/c_laws/) against the Python laws, without FMI: a small
driver (tests/native_host/law_driver.c) runs the C law on the parameters and
inputs the Python law gets, sample by sample, so that a difference shows at
the sample where it starts.  Fast: the mutation tool's first line for the C
laws; the FMUs and the closed loops are tests/test_c_twins.py."""

import dataclasses
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from helpers import ROOT
from heli_lqri_law import LQRILaw, LQRIParameters, Nominal, design
from heli_nn_law import NN_MAX_NODES, AdaptiveNNLaw, LawParameters, NominalModel

C_LAWS = ROOT / "fmu_src" / "c_laws"
HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    out = tmp_path_factory.mktemp("law_driver") / "law_driver"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{C_LAWS}",
                    str(HERE / "native_host" / "law_driver.c"), str(C_LAWS / "heli_nn_law.c"),
                    str(C_LAWS / "heli_lqri_law.c"), str(C_LAWS / "controller_common.c"), "-lm", "-o", str(out)],
                   check=True)
    return out


def _flat(params) -> dict:
    d = dataclasses.asdict(params)
    nominal = d.pop("nominal")
    return {**{k: float(v) for k, v in d.items()}, **{f"{k}_nom": float(v) for k, v in nominal.items()}}


def _script(params: dict, lines) -> str:
    return "".join(f"{k} {v!r}\n" for k, v in params.items()) + "".join(f"{line}\n" for line in lines)


def c_law(driver, kind: str, params: dict, lines) -> str:
    proc = subprocess.run([str(driver), kind], input=_script(params, lines), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def c_steps(driver, kind, params, steps) -> np.ndarray:
    lines = ["step " + " ".join(repr(float(x)) for x in (h, *inputs)) for h, inputs in steps]
    out = c_law(driver, kind, params, lines)
    return np.array([[float.fromhex(x) for x in row.split()] for row in out.splitlines()])


def python_steps(law, steps) -> np.ndarray:
    rows = []
    for h, inputs in steps:
        row = list(law.step(*inputs, h))
        rows.append(row + [0.0] * (10 - len(row)))
    return np.array(rows)


FINITE = dict(allow_nan=False, allow_infinity=False)
NN = st.builds(
    LawParameters, k1_pitch=st.floats(0.1, 40), k1_yaw=st.floats(0.1, 40), k2_pitch=st.floats(0.1, 40),
    k2_yaw=st.floats(0.1, 40), gamma=st.floats(1e-3, 2.0), F_pitch=st.floats(0.5, 40), F_yaw=st.floats(0.5, 40),
    Gamma_w=st.floats(0.01, 2000), sigma_1=st.floats(1e-5, 1.0), S_max=st.floats(1, 40),
    use_observer=st.booleans(), use_nn=st.booleans(), nn_nodes=st.integers(1, 48), nn_width=st.floats(0.3, 6),
    nn_seed=st.integers(0, 2**31 - 1), nn_scale_angle=st.floats(0.05, 3), nn_scale_rate=st.floats(0.1, 5),
    nn_scale_u=st.floats(1, 50),
    nominal=st.builds(NominalModel, Jp=st.floats(0.005, 0.1), Jy=st.floats(0.005, 0.1), Ma=st.floats(0, 3),
                      Dp=st.floats(0, 1), Dy=st.floats(0, 1), la=st.floats(0, 0.3), Kpp=st.floats(1e-4, 0.3),
                      Kpy=st.floats(-0.1, 0.1), Kyp=st.floats(-0.1, 0.1), Kyy=st.floats(1e-4, 0.3),
                      g=st.floats(1, 20)))
INPUTS = st.lists(st.floats(-2.0, 2.0, **FINITE), min_size=10, max_size=10)
STEPS = st.lists(st.tuples(st.floats(1e-5, 0.05), INPUTS), min_size=1, max_size=60)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(params=NN, steps=STEPS)
def test_the_c_nn_law_steps_as_the_python_law(driver, params, steps):
    # Where h Gamma_w sigma_1 >= 1 the Euler step of (35) flips and amplifies the weights every sample
    # (a numerically unstable adaptation): there rounding grows by that factor per step in either twin.
    assume(all(h * params.Gamma_w * params.sigma_1 < 1.0 for h, _ in steps))
    got = c_steps(driver, "nn", _flat(params), steps)
    want = python_steps(AdaptiveNNLaw(params), steps)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_a_long_run_of_the_c_nn_law_follows_the_python_law(driver):
    """20 000 samples of smooth inputs at the defaults: weights, observer and u_prev carried the whole way."""
    t = np.arange(20000) * 1e-3
    inputs = np.column_stack([0.1 * np.sin(t), 0.3 * np.sin(0.7 * t), 0.1 * np.cos(t), 0.21 * np.cos(0.7 * t),
                              0.17 * np.sin(t), 0.43 * np.sin(t), 0.17 * np.cos(t), 0.43 * np.cos(t),
                              -0.17 * np.sin(t), -0.43 * np.sin(t)])
    steps = [(1e-3, row) for row in inputs]
    params = LawParameters()
    np.testing.assert_allclose(c_steps(driver, "nn", _flat(params), steps),
                               python_steps(AdaptiveNNLaw(params), steps), rtol=1e-9, atol=1e-12)


NN_BAD = st.builds(
    LawParameters, k1_pitch=st.sampled_from([4.07, 0.0, -1.5, math.nan, math.inf, 1e-300]),
    gamma=st.sampled_from([0.00399, 0.0, -1e-3, 1e-12, 1e-16]),
    S_max=st.sampled_from([24.0, 0.0, -24.0, math.inf]), nn_width=st.sampled_from([2.0, 0.0, 1e-20, -3.0]),
    nn_nodes=st.sampled_from([32, 0, -5, NN_MAX_NODES, NN_MAX_NODES + 1, 5000]),
    nn_seed=st.sampled_from([1, 0, -1, -2**31]),
    nominal=st.builds(NominalModel, Jp=st.sampled_from([0.0215, 0.0, -1.0, math.nan]),
                      g=st.sampled_from([9.81, 0.0, -9.81, math.inf]), Ma=st.sampled_from([1.075, -1.0, math.nan]),
                      Dy=st.sampled_from([0.022, -0.5]), Kpp=st.sampled_from([0.0011, 0.0, 1e3]),
                      Kpy=st.sampled_from([0.0021, 0.0]), Kyp=st.sampled_from([-0.0027, 1.0]),
                      la=st.sampled_from([0.002, -0.1, 0.5])))


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(params=NN_BAD)
def test_the_c_nn_law_refuses_parameters_in_the_python_laws_words(driver, params):
    problems = params.problems()
    assert c_law(driver, "nn", _flat(params), ["problems"]).strip() == ("; ".join(problems) or "ok")


LQRI = st.builds(LQRIParameters, q_angle=st.floats(1e-2, 1e7), q_rate=st.floats(1e-6, 1e2), q_int=st.floats(1e-2, 1e9),
                 r=st.floats(1e-6, 1.0), S_max=st.floats(1, 40),
                 nominal=st.builds(Nominal, Jp=st.floats(0.005, 0.1), Jy=st.floats(0.005, 0.1), Ma=st.floats(0, 3),
                                   Dp=st.floats(0, 1), Dy=st.floats(0, 1), la=st.floats(0, 0.3),
                                   Kpp=st.floats(0.01, 0.3), Kpy=st.floats(-0.1, 0.1), Kyp=st.floats(-0.1, 0.1),
                                   Kyy=st.floats(0.01, 0.3), g=st.floats(1, 20)))


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(params=LQRI)
def test_the_c_lqri_design_is_the_python_design_bit_for_bit(driver, params):
    out = c_law(driver, "lqri", _flat(params), ["gain"]).split()
    np.testing.assert_array_equal(np.array([float.fromhex(x) for x in out]).reshape(2, 6), design(params))


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(params=LQRI, steps=STEPS)
def test_the_c_lqri_law_steps_as_the_python_law_bit_for_bit(driver, params, steps):
    np.testing.assert_array_equal(c_steps(driver, "lqri", _flat(params), steps),
                                  python_steps(LQRILaw(params), steps))


LQRI_BAD = st.builds(LQRIParameters, q_angle=st.sampled_from([11.6, 0.0, -1.0, math.nan]),
                     r=st.sampled_from([0.001736, 0.0, math.inf]), S_max=st.sampled_from([24.0, -1.0]),
                     nominal=st.builds(Nominal, Jp=st.sampled_from([0.0215, 0.0, math.nan]),
                                       g=st.sampled_from([9.81, 0.0]), Kpp=st.sampled_from([0.0011, 0.0]),
                                       Kpy=st.sampled_from([0.0021, 0.0]), Kyy=st.sampled_from([0.0022, 1e-20])))


@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
@given(params=LQRI_BAD)
def test_the_c_lqri_law_refuses_parameters_in_the_python_laws_words(driver, params):
    assert c_law(driver, "lqri", _flat(params), ["problems"]).strip() == _problems_text("lqri", params)


@pytest.mark.parametrize("x", [0.0, -0.0, 1.0, -1.5, 4.07, 1e-12, 1e-5, 1e-4, 0.00399, 123456789.0, 1e16, 1.5e16,
                               2.5e-308, 5e-324, 1.7976931348623157e308, 0.1 + 0.2, math.pi, -math.inf, math.nan],
                         ids=repr)
def test_the_c_laws_print_a_float_as_python_does(driver, x):
    """py_repr() is what makes the refusals' numbers read alike: 'got 1e-05', 'got -1.5', 'got nan'."""
    params = _flat(LawParameters(k1_pitch=-abs(x) if x == x else x))
    text = c_law(driver, "nn", params, ["problems"]).strip()
    assert text.startswith(f"k1_pitch must be a finite number > 0, got {-abs(x) if x == x else x!r}")


NN_REAL = ("k1_pitch", "k1_yaw", "k2_pitch", "k2_yaw", "gamma", "F_pitch", "F_yaw", "Gamma_w", "sigma_1", "S_max",
           "nn_width", "nn_scale_angle", "nn_scale_rate", "nn_scale_u")
NOMINAL = tuple(f.name for f in dataclasses.fields(NominalModel))
BAD_VALUES = (0.0, -2.5, math.nan, math.inf, -math.inf)


def _with(params, name: str, value: float):
    """``params`` with one parameter (a ``*_nom`` one in the nominal model) set to ``value``."""
    if name.endswith("_nom"):
        return dataclasses.replace(params, nominal=dataclasses.replace(params.nominal, **{name[:-4]: value}))
    return dataclasses.replace(params, **{name: value})


def _problems_text(law: str, params) -> str:
    """What the Python twin refuses ``params`` with, as one line: its problems, else the design's error."""
    problems = params.problems()
    if not problems and law == "lqri":
        try:
            design(params)
        except ValueError as exc:
            problems = [str(exc)]
    return "; ".join(problems) or "ok"


OWN_NAMES = ([("nn", n) for n in NN_REAL + tuple(f"{n}_nom" for n in NOMINAL)]
             + [("lqri", n) for n in ("q_angle", "q_rate", "q_int", "r", "S_max") + tuple(f"{n}_nom" for n in NOMINAL)])


@pytest.mark.parametrize("law,name", OWN_NAMES, ids=[f"{law}-{name}" for law, name in OWN_NAMES])
def test_every_parameter_is_refused_under_its_own_name(driver, law, name):
    defaults = LawParameters() if law == "nn" else LQRIParameters()
    for value in BAD_VALUES:
        params = _with(defaults, name, value)
        assert c_law(driver, law, _flat(params), ["problems"]).strip() == _problems_text(law, params), (name, value)


@pytest.mark.parametrize("gamma,where", [(1e-10, "theta = 1.5708 rad"), (1e-12, "theta = 0 rad"), (1e-8, None)],
                         ids=["singular-at-pi/2-only", "singular-at-0", "well-conditioned"])
def test_the_conditioning_refusal_names_the_first_angle_where_it_fails(driver, gamma, where):
    """With no pitch thrust and a heavy, far centre of mass, P's yaw row is 12 times larger at
    theta = pi/2 than at 0, and so is P P^T + gamma I's condition number squared: a gamma can
    leave it singular at pi/2 only."""
    params = LawParameters(gamma=gamma, nominal=NominalModel(Kpp=0.0, Kpy=0.0, Kyp=1.0, Kyy=1.0, Ma=3.0, la=0.3))
    want = _problems_text("nn", params)
    assert (where in want) if where else want == "ok"
    assert c_law(driver, "nn", _flat(params), ["problems"]).strip() == want


@pytest.mark.parametrize("gamma", [1e-13, 3e-12, 1e-11, 2e-9])
def test_the_condition_number_in_a_refusal_is_the_python_laws(driver, gamma):
    """Both rows of P non-zero and parallel (rank 1): P P^T + gamma I has eigenvalues gamma and
    |P|^2 + gamma, coupled through its off-diagonal entry; the refusal prints the condition number
    to three digits, so every term of it must be right."""
    params = LawParameters(gamma=gamma, nominal=NominalModel(Kpp=0.1, Kpy=0.2, Kyp=0.05, Kyy=0.1, Ma=2.0, la=0.2))
    want = _problems_text("nn", params)
    assert "condition number" in want or gamma == 2e-9
    assert c_law(driver, "nn", _flat(params), ["problems"]).strip() == want


@pytest.mark.parametrize("nominal", [
    dict(Kpp=0.1, Kpy=0.2, Kyp=0.05, Kyy=0.1),  # rank 1: parallel rows
    dict(Kyp=0.0, Kyy=0.0),  # no yaw thrust
    dict(Kyp=0.0, Kyy=1e-20),  # a yaw row of 1e-20
    dict(Kpp=0.0, Kyp=0.0),  # the pitch voltage does nothing
], ids=["parallel-rows", "no-yaw-row", "tiny-yaw-row", "no-pitch-column"])
def test_the_lqri_twins_refuse_a_singular_input_matrix_alike(driver, nominal):
    params = LQRIParameters(nominal=Nominal(**nominal))
    want = _problems_text("lqri", params)
    assert "P(0) is singular" in want
    assert c_law(driver, "lqri", _flat(params), ["problems"]).strip() == want


# ---- memory safety: the laws built with AddressSanitizer and UBSan -----------------------------------------
@pytest.fixture(scope="module")
def sanitized_driver(tmp_path_factory):
    out = tmp_path_factory.mktemp("law_driver_asan") / "law_driver"
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
                           "-fno-sanitize-recover=all", f"-I{C_LAWS}", str(HERE / "native_host" / "law_driver.c"),
                           str(C_LAWS / "heli_nn_law.c"), str(C_LAWS / "heli_lqri_law.c"),
                           str(C_LAWS / "controller_common.c"), "-lm", "-o", str(out)], capture_output=True, text=True)
    if proc.returncode != 0 and "sanitize" in proc.stderr:
        pytest.skip(f"no sanitizer runtime: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 0, proc.stderr
    return out


def _memory_cases():
    t = np.arange(300) * 1e-3
    inputs = np.column_stack([0.1 * np.sin(t), 0.3 * np.sin(0.7 * t), 0.1 * np.cos(t), 0.21 * np.cos(0.7 * t),
                              0.17 * np.sin(t), 0.43 * np.sin(t), 0.17 * np.cos(t), 0.43 * np.cos(t),
                              -0.17 * np.sin(t), -0.43 * np.sin(t)])
    lines = ["step " + " ".join(repr(float(x)) for x in (1e-3, *row)) for row in inputs]
    nn = [LawParameters(), LawParameters(use_observer=False), LawParameters(nn_nodes=1),
          LawParameters(nn_nodes=NN_MAX_NODES), LawParameters(use_nn=False, S_max=1.0)]
    lqri = [LQRIParameters(), LQRIParameters(nominal=Nominal(Ma=0.0, la=0.0)),
            LQRIParameters(q_angle=1e7, q_int=1e9, r=1e-6), LQRIParameters(nominal=Nominal(Kpy=0.0, Kyp=0.0))]
    bad = [("nn", LawParameters(nn_nodes=0), ["problems"]), ("nn", LawParameters(gamma=1e-16), ["problems"]),
           ("lqri", LQRIParameters(nominal=Nominal(Kpp=0.0, Kpy=0.0)), ["problems"])]
    return ([("nn", p, ["problems", *lines]) for p in nn] + [("lqri", p, ["problems", "gain", *lines]) for p in lqri]
            + bad)


def test_the_c_laws_are_memory_safe(driver, sanitized_driver):
    """Every path of both laws (design, refusals, steps with and without the observer and the NN, one
    node and the most) under AddressSanitizer and UBSan: no access past an array and no undefined
    behaviour, which no comparison of outputs sees; and the same outputs as the optimised build."""
    for kind, params, lines in _memory_cases():
        script = _script(_flat(params), lines)
        checked = subprocess.run([str(sanitized_driver), kind], input=script, capture_output=True, text=True)
        assert checked.returncode == 0, (kind, params, checked.stderr[-2000:])
        plain = subprocess.run([str(driver), kind], input=script, capture_output=True, text=True)
        assert checked.stdout == plain.stdout, (kind, params)
