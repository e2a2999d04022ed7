"""The nominal model shared by both controllers: Table 1 and Q, P of eqs (6)-(7) against values
written out by hand, on a model whose pitch and yaw parameters all differ."""

import math

import pytest

from heli_nominal import NominalModel, nominal_p, nominal_q

M = NominalModel(Jp=0.019, Jy=0.027, Ma=1.21, Dp=0.0093, Dy=0.031, la=0.13, Kpp=0.0013, Kpy=0.0018,
                 Kyp=-0.0024, Kyy=0.0026, g=9.79)  # la large: the Ma la^2 terms matter


def test_table1():
    """Paper Table 1, the one place it is written (the plant's defaults come from it too)."""
    assert NominalModel() == NominalModel(Jp=0.0215, Jy=0.0237, Ma=1.075, Dp=0.0071, Dy=0.022, la=0.002,
                                          Kpp=0.0011, Kpy=0.0021, Kyp=-0.0027, Kyy=0.0022, g=9.81)


@pytest.mark.parametrize("theta,theta_dot,phi_dot", [(0.0, 0.0, 0.0), (0.4, 0.7, -1.3), (-0.9, -0.2, 2.1),
                                                     (1.2, 1.5, 0.6)])
def test_drift_q_by_hand(theta, theta_dot, phi_dot):
    """(6): Q1 = (-Ma g la cos - Dp theta' - Ma la^2 phi'^2 sin cos) / (Jp + Ma la^2),
    Q2 = (-Dy phi' + 2 Ma la^2 phi' theta' sin cos) / (Jy + Ma la^2 cos^2)."""
    s, c = math.sin(theta), math.cos(theta)
    mal2 = 1.21 * 0.13 ** 2
    q1 = (-1.21 * 9.79 * 0.13 * c - 0.0093 * theta_dot - mal2 * phi_dot ** 2 * s * c) / (0.019 + mal2)
    q2 = (-0.031 * phi_dot + 2 * mal2 * phi_dot * theta_dot * s * c) / (0.027 + mal2 * c * c)
    assert nominal_q(M, theta, theta_dot, phi_dot) == pytest.approx((q1, q2), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("theta", [0.0, 0.5, -1.0, 1.4])
def test_input_p_by_hand(theta):
    """(7): the pitch row over Jp + Ma la^2, the yaw row over Jy + Ma la^2 cos^2."""
    mal2 = 1.21 * 0.13 ** 2
    jp, jy = 0.019 + mal2, 0.027 + mal2 * math.cos(theta) ** 2
    (p11, p12), (p21, p22) = nominal_p(M, theta)
    assert (p11, p12, p21, p22) == pytest.approx((0.0013 / jp, 0.0018 / jp, -0.0024 / jy, 0.0026 / jy), rel=1e-13)
