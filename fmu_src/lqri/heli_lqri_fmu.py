"""FMI 2.0 Co-Simulation adapter around :mod:`heli_lqri_law` (pythonfmu).

The interface is ``heli_lqri_interface.LQRIController``, shared with the
FMI 3.0 twin ``heli_lqri_fmu3``; the life cycle is
``heli_fmu_common.ControllerCore`` as pythonfmu's slave in
``heli_fmi2_slave``.
"""

# ControllerSlave under the name pythonfmu looks for (see heli_fmi2_slave's docstring).
from heli_fmi2_slave import ControllerSlave as Fmi2Slave, pin_globals
from heli_lqri_interface import LQRIController

pin_globals(globals())  # pythonfmu 0.7 releases this module's globals once per instantiation


class HeliLQRI(LQRIController, Fmi2Slave):
    """LQR with integral action, gravity feed-forward and anti-windup (baseline, FMI 2.0)."""
