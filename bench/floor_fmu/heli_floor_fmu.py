"""A do-nothing pythonfmu slave with HeliController's interface: the cost
floor of one pythonfmu step through fmpy, for bench/bench_core.py."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial

from heli_controller_interface import REAL_PARAMETERS
from heli_fmu_common import INPUTS, OUTPUTS


class HeliFloor(Fmi2Slave):
    """Same variables as HeliController; do_step does nothing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, _, desc in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=desc))
        for name, _, desc in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, description=desc))
        for name, _, desc, _, _ in REAL_PARAMETERS:
            setattr(self, name, 1.0)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=desc))

    def do_step(self, current_time, step_size):
        return True
