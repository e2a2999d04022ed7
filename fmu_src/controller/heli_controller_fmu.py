"""FMI 2.0 Co-Simulation adapter around :mod:`heli_nn_law` (built with pythonfmu).

The interface (variables, defaults, how the law is made and stepped) is
``heli_controller_interface.NNController``, shared with the FMI 3.0 twin
``heli_controller_fmu3``; the life cycle, the checks and the state capture
are ``heli_fmu_common.ControllerCore``, as pythonfmu's slave in
``heli_fmi2_slave``.  The control law itself is in ``heli_nn_law``.  The
module name is unique on purpose: every Python FMU in a process shares one
``sys.modules``.
"""

# ControllerSlave under the name pythonfmu looks for (see heli_fmi2_slave's docstring).
from heli_fmi2_slave import ControllerSlave as Fmi2Slave, pin_globals
from heli_controller_interface import NNController

pin_globals(globals())  # pythonfmu 0.7 releases this module's globals once per instantiation


class HeliController(NNController, Fmi2Slave):
    """Adaptive RBF-NN controller with disturbance observer for the 2-DOF helicopter (FMI 2.0)."""
