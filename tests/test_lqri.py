"""The LQR + integral baseline: its design, its FMU, and a closed loop."""

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.linalg import solve_continuous_are

from heli_cosim.fmu import FmuFile
from heli_cosim.master import Master
from heli_cosim.metrics import compute_metrics
from heli_cosim.scenario import load_scenario, parse_scenario
from heli_lqri_law import BRYSON, LQRILaw, LQRIParameters, care, design

from helpers import SCENARIOS


def test_riccati_solution_matches_scipy():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(6, 6))
    b = rng.normal(size=(6, 2))
    q = np.diag(rng.uniform(1, 10, 6))
    r = np.diag([0.5, 2.0])
    np.testing.assert_allclose(care(a, b, q, r), solve_continuous_are(a, b, q, r), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("weights", [{}, BRYSON], ids=["tuned defaults", "Bryson"])
def test_design_stabilises_the_linearisation(weights):
    params = LQRIParameters(**weights)
    k = design(params)
    m = params.nominal
    mal2 = m.Ma * m.la ** 2
    a = np.zeros((6, 6))
    a[0, 2] = a[1, 3] = a[4, 0] = a[5, 1] = 1
    a[2, 2], a[3, 3] = -m.Dp / (m.Jp + mal2), -m.Dy / (m.Jy + mal2)
    b = np.zeros((6, 2))
    b[2:4] = [[m.Kpp / (m.Jp + mal2), m.Kpy / (m.Jp + mal2)], [m.Kyp / (m.Jy + mal2), m.Kyy / (m.Jy + mal2)]]
    assert np.max(np.linalg.eigvals(a - b @ k).real) < -0.1


def test_anti_windup_freezes_the_integrators():
    law = LQRILaw(LQRIParameters(**BRYSON))  # gentle weights: a small error does not saturate
    law.step(0.5, 0.5, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)  # a large error saturates both inputs
    assert law.integral == [0.0, 0.0]
    law.step(0.001, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 1e-3)  # a small one integrates
    assert law.integral[0] == pytest.approx(1e-6)


def test_fmu_interface_equals_the_controllers(fmus, controller_file):
    assert validate_fmu(str(fmus["HeliLQRI"])) == []
    with FmuFile(fmus["HeliLQRI"], "HeliLQRI") as lqri:
        for causality in ("input", "output"):
            assert lqri.names(causality) == controller_file.names(causality)
        assert lqri.variables["q_angle"].unit and float(lqri.variables["Jp_nom"].start) == 0.0215


def test_closed_loop_bounded_and_tracking(fmus, plant_file):
    scenario = load_scenario(SCENARIOS / "paper_case1.toml").data
    scenario = {**scenario, "controller_fmu": "HeliLQRI",
                "controller": {"S_max": 24.0}}  # the NN controller's keys do not apply
    with FmuFile(fmus["HeliLQRI"], "HeliLQRI") as lqri, Master(lqri, plant_file) as m:
        r = m.run(parse_scenario(scenario))
    d = r.data
    assert r.complete and np.all(np.isfinite(d.view(np.float64)))
    assert np.abs(d["Vp"]).max() <= 24.0 and np.abs(d["Vy"]).max() <= 24.0
    assert np.all(d["xi_hat_pitch"] == 0) and np.all(d["nn_yaw"] == 0)  # outputs it does not have read 0
    metrics = compute_metrics(d, 10.0)
    assert metrics["pitch"]["max_abs_error"] < np.radians(3) and metrics["yaw"]["max_abs_error"] < np.radians(3)
