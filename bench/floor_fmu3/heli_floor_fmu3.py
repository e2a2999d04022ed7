"""A do-nothing pythonfmu3 slave with HeliController's interface: the cost
floor of one pythonfmu3 step (FMI 3.0) through fmpy, for bench/bench_fmi3.py.
The FMI 3.0 twin of bench/floor_fmu (a module name of its own: both may be
loaded into one interpreter)."""

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64
from pythonfmu3.enums import Fmi3Initial

from heli_controller_interface import REAL_PARAMETERS
from heli_fmu_common import INPUTS, OUTPUTS


class HeliFloor(Fmi3Slave):
    """Same variables as HeliController's FMI 3.0 twin (and its independent time); do_step does nothing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, _, desc in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.input,
                                           variability=Fmi3Variability.continuous, description=desc))
        for name, _, desc in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output,
                                           variability=Fmi3Variability.continuous,
                                           initial=Fmi3Initial.exact, description=desc))
        for name, _, desc, _, _ in REAL_PARAMETERS:
            setattr(self, name, 1.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.fixed, description=desc))
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, description="Simulation time"))

    def do_step(self, current_time, step_size):
        return True
