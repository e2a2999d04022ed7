"""The 2-DOF helicopter's nominal model as the controllers see it: the
parameters of paper Table 1 and the drift vector Q and input matrix P of
eqs (6)-(7).  Plain Python, no FMI import: shipped inside every controller
FMU (identical copies from this one file) and imported by tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["NominalModel", "nominal_q", "nominal_p"]


@dataclass
class NominalModel:
    """Plant parameters the controller believes in (paper Table 1).

    Attributes are SI: ``Jp``, ``Jy`` [kg m^2]; ``Ma`` [kg]; ``Dp``, ``Dy``
    viscous friction [N m s/rad] (printed as "N/V" in Table 1); ``la`` [m];
    ``Kpp``, ``Kpy``, ``Kyp``, ``Kyy`` thrust-torque constants [N m/V];
    ``g`` [m/s^2].
    """

    Jp: float = 0.0215
    Jy: float = 0.0237
    Ma: float = 1.0750
    Dp: float = 0.0071
    Dy: float = 0.0220
    la: float = 0.002
    Kpp: float = 0.0011
    Kpy: float = 0.0021
    Kyp: float = -0.0027
    Kyy: float = 0.0022
    g: float = 9.81


def nominal_q(m: NominalModel, theta: float, theta_dot: float, phi_dot: float):
    """Drift vector Q(x1, x2) of (6) [rad/s^2], as a tuple (q_pitch, q_yaw)."""
    s, c = math.sin(theta), math.cos(theta)
    mal2 = m.Ma * m.la * m.la
    q1 = (-m.Ma * m.g * m.la * c - m.Dp * theta_dot - mal2 * phi_dot * phi_dot * s * c) / (m.Jp + mal2)
    q2 = (-m.Dy * phi_dot + 2.0 * mal2 * phi_dot * theta_dot * s * c) / (m.Jy + mal2 * c * c)
    return q1, q2


def nominal_p(m: NominalModel, theta: float):
    """Input matrix P(x1) of (7) [rad/(s^2 V)], as ((p11, p12), (p21, p22))."""
    c = math.cos(theta)
    mal2 = m.Ma * m.la * m.la
    jp = m.Jp + mal2
    jy = m.Jy + mal2 * c * c
    return (m.Kpp / jp, m.Kpy / jp), (m.Kyp / jy, m.Kyy / jy)
