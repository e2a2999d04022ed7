"""FMI 2.0 Co-Simulation adapter around :mod:`heli_lqri_law` (pythonfmu).

Same inputs and outputs as HeliController, so a scenario switches
controllers with one key; the outputs it does not have (the observer
estimate and the NN term) read 0.
"""

import math

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from heli_fmu_common import (INPUTS, NOMINAL_NAMES, NOMINAL_PARAMETERS, add_units_and_bounds,
                             fast_get_real, fast_set_real, register_interface)
from heli_lqri_law import LQRILaw, LQRIParameters, Nominal

REAL_PARAMETERS = (
    ("q_angle", "1/rad2", "LQR weight on each angle error", 1e-12, None),
    ("q_rate", "s2/rad2", "LQR weight on each rate error", 1e-12, None),
    ("q_int", "1/(rad2.s2)", "LQR weight on each integrated angle error", 1e-12, None),
    ("r", "1/V2", "LQR weight on each input voltage", 1e-12, None),
    ("S_max", "V", "Saturation bound of the applied voltages", 1e-12, None),
) + NOMINAL_PARAMETERS


class HeliLQRI(Fmi2Slave):
    """LQR with integral action, gravity feed-forward and anti-windup (baseline)."""

    author = "heli-cosim"
    description = ("LQR + integral baseline for the 2-DOF helicopter, designed on the linearisation "
                   "at theta = 0 from its nominal parameters; same interface as HeliController")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = LQRIParameters()
        for name, _, _, _, _ in REAL_PARAMETERS:
            source = defaults.nominal if name.endswith("_nom") else defaults
            setattr(self, name, float(getattr(source, name[:-4] if name.endswith("_nom") else name)))
        self._law = None
        self._init_error = None
        register_interface(self, REAL_PARAMETERS)

    def set_real(self, vrs, values):
        fast_set_real(self, vrs, values)

    def get_real(self, vrs):
        return fast_get_real(self, vrs)

    def to_xml(self, model_options=dict()):
        return add_units_and_bounds(super().to_xml(model_options), REAL_PARAMETERS, {})

    def _parameters(self) -> LQRIParameters:
        nominal = Nominal(**{n: getattr(self, n + "_nom") for n in NOMINAL_NAMES})
        return LQRIParameters(q_angle=self.q_angle, q_rate=self.q_rate, q_int=self.q_int, r=self.r,
                              S_max=self.S_max, nominal=nominal)

    def exit_initialization_mode(self):
        try:
            self._law = LQRILaw(self._parameters())
            self._init_error = None
        except ValueError as exc:
            self._law = None
            self._init_error = f"invalid parameter: {exc}"
            self.log(self._init_error, Fmi2Status.error)

    def do_step(self, current_time, step_size):
        law = self._law
        if law is None:
            self.log(self._init_error or "do_step called before initialization", Fmi2Status.error)
            return False
        values = (self.theta, self.phi, self.theta_dot, self.phi_dot, self.theta_ref,
                  self.phi_ref, self.theta_ref_dot, self.phi_ref_dot, self.theta_ref_ddot,
                  self.phi_ref_ddot)
        if not math.isfinite(math.fsum(values)):
            bad = [name for (name, _, _), v in zip(INPUTS, values) if not math.isfinite(v)]
            self.log(f"non-finite input {', '.join(bad) or 'sum'} at t = {current_time:.6g} s; "
                     "step refused, state unchanged", Fmi2Status.error)
            return False
        (self.Vp, self.Vy, self.u_pitch, self.u_yaw, self.e_pitch, self.e_yaw) = law.step(*values, step_size)
        return True

    def _get_fmu_state(self):
        state = {v.name: v.getter() for v in self.vars.values()}
        state["__law__"] = None if self._law is None else self._law.get_state()
        state["__init_error__"] = self._init_error
        return state

    def _set_fmu_state(self, state):
        for v in self.vars.values():
            if v.name in state and v.setter is not None:
                v.setter(state[v.name])
        self._init_error = state.get("__init_error__")
        law_state = state.get("__law__")
        self._law = None if law_state is None else LQRILaw(self._parameters())
        if self._law is not None:
            self._law.set_state(law_state)
