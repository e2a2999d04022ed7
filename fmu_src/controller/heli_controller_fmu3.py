"""FMI 3.0 Co-Simulation adapter around :mod:`heli_nn_law` (built with pythonfmu3).

The FMI 3.0 twin of ``heli_controller_fmu``: the same interface
(``heli_controller_interface.NNController``), the same law, the same life
cycle (``heli_fmu_common.ControllerCore``), as pythonfmu3's slave in
``heli_fmi3_slave``.  The module name differs from the FMI 2.0 adapter's on
purpose: both twins may be loaded into one process, which has one
``sys.modules``.
"""

# ControllerSlave under the name pythonfmu3 looks for (see heli_fmi3_slave's docstring).
from heli_fmi3_slave import ControllerSlave as Fmi3Slave
from heli_controller_interface import NNController


class HeliController(NNController, Fmi3Slave):
    """Adaptive RBF-NN controller with disturbance observer for the 2-DOF helicopter (FMI 3.0)."""
