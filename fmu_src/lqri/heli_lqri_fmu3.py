"""FMI 3.0 Co-Simulation adapter around :mod:`heli_lqri_law` (pythonfmu3).

The FMI 3.0 twin of ``heli_lqri_fmu``: the same interface
(``heli_lqri_interface.LQRIController``), the same law and life cycle, as
pythonfmu3's slave in ``heli_fmi3_slave``.
"""

# ControllerSlave under the name pythonfmu3 looks for (see heli_fmi3_slave's docstring).
from heli_fmi3_slave import ControllerSlave as Fmi3Slave
from heli_lqri_interface import LQRIController


class HeliLQRI(LQRIController, Fmi3Slave):
    """LQR with integral action, gravity feed-forward and anti-windup (baseline, FMI 3.0)."""
