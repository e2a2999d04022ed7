"""What every heli-cosim Python controller FMU shares: the interface (the
names are a contract: a scenario switches controllers with one key), units,
the modelDescription post-processing, and :class:`ControllerSlave`, the FMI
life cycle with fast Real access and the checks of every call.

This module is shipped inside each controller FMU.  Every copy is built from
this one file, so FMUs sharing one interpreter (one ``sys.modules``) also
share one identical module.  No FMI import beyond pythonfmu's variables.
"""

import math
from operator import attrgetter
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

INPUTS = (
    ("theta", "rad", "Measured pitch angle"),
    ("phi", "rad", "Measured yaw angle"),
    ("theta_dot", "rad/s", "Measured pitch rate"),
    ("phi_dot", "rad/s", "Measured yaw rate"),
    ("theta_ref", "rad", "Pitch reference theta_d"),
    ("phi_ref", "rad", "Yaw reference phi_d"),
    ("theta_ref_dot", "rad/s", "First derivative of the pitch reference"),
    ("phi_ref_dot", "rad/s", "First derivative of the yaw reference"),
    ("theta_ref_ddot", "rad/s2", "Second derivative of the pitch reference"),
    ("phi_ref_ddot", "rad/s2", "Second derivative of the yaw reference"),
)

OUTPUTS = (
    ("Vp", "V", "Applied pitch motor voltage sat(u_pitch), eq. (8)"),
    ("Vy", "V", "Applied yaw motor voltage sat(u_yaw), eq. (8)"),
    ("u_pitch", "V", "Pitch control u before saturation, u = P^T v"),
    ("u_yaw", "V", "Yaw control u before saturation, u = P^T v"),
    ("e_pitch", "rad", "Pitch tracking error z1 = theta - theta_ref"),
    ("e_yaw", "rad", "Yaw tracking error z1 = phi - phi_ref"),
    ("xi_hat_pitch", "rad/s2", "Observer estimate of the lumped pitch disturbance Xi_hat"),
    ("xi_hat_yaw", "rad/s2", "Observer estimate of the lumped yaw disturbance Xi_hat"),
    ("nn_pitch", "rad/s2", "NN compensation term F^-1 W_hat^T H, pitch"),
    ("nn_yaw", "rad/s2", "NN compensation term F^-1 W_hat^T H, yaw"),
)

# The controller's nominal plant model (default: Table 1).
# name, unit, description, min, max.  FMI min is inclusive: "must be > 0" is
# declared as min = 1e-12 (the law itself rejects 0 exactly).
NOMINAL_PARAMETERS = (
    ("Jp_nom", "kg.m2", "Nominal pitch moment of inertia J_p", 1e-12, None),
    ("Jy_nom", "kg.m2", "Nominal yaw moment of inertia J_y", 1e-12, None),
    ("Ma_nom", "kg", "Nominal body mass M_a", 0.0, None),
    ("Dp_nom", "N.m.s/rad", "Nominal pitch viscous friction D_p", 0.0, None),
    ("Dy_nom", "N.m.s/rad", "Nominal yaw viscous friction D_y", 0.0, None),
    ("la_nom", "m", "Nominal centre-of-mass distance l_a", 0.0, None),
    ("Kpp_nom", "N.m/V", "Nominal thrust torque constant K_pp", None, None),
    ("Kpy_nom", "N.m/V", "Nominal thrust torque constant K_py", None, None),
    ("Kyp_nom", "N.m/V", "Nominal thrust torque constant K_yp", None, None),
    ("Kyy_nom", "N.m/V", "Nominal thrust torque constant K_yy", None, None),
    ("g_nom", "m/s2", "Nominal gravitational acceleration g", 1e-12, None),
)
NOMINAL_NAMES = ("Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy", "g")

UNITS = {
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
    "V": {"kg": "1", "m": "2", "s": "-3", "A": "-1"},
    "1/s": {"s": "-1"},
    "1": {},
    "kg.m2": {"kg": "1", "m": "2"},
    "kg": {"kg": "1"},
    "m": {"m": "1"},
    "m/s2": {"m": "1", "s": "-2"},
    "N.m.s/rad": {"kg": "1", "m": "2", "s": "-1", "rad": "-1"},
    "N.m/V": {"s": "1", "A": "1"},
    "1/V2": {"kg": "-2", "m": "-4", "s": "6", "A": "2"},
    "1/rad2": {"rad": "-2"},
    "s2/rad2": {"s": "2", "rad": "-2"},
    "1/(rad2.s2)": {"rad": "-2", "s": "-2"},
}


def register_interface(slave, real_parameters) -> None:
    """Create the attributes and register the inputs, outputs and Real
    parameters (``(name, unit, description, min, max)`` rows; their attributes
    must already hold the defaults)."""
    for name, _, desc in INPUTS + OUTPUTS:
        setattr(slave, name, 0.0)
    for name, _, desc in INPUTS:
        slave.register_variable(Real(name, causality=Fmi2Causality.input,
                                     variability=Fmi2Variability.continuous, description=desc))
    for name, _, desc in OUTPUTS:
        slave.register_variable(Real(name, causality=Fmi2Causality.output,
                                     variability=Fmi2Variability.continuous,
                                     initial=Fmi2Initial.exact, description=desc))
    for name, _, desc, _, _ in real_parameters:
        slave.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                     variability=Fmi2Variability.fixed, description=desc))


def add_units_and_bounds(root: Element, real_parameters, integer_bounds) -> Element:
    """Write the units, min and max pythonfmu cannot write, and the
    UnitDefinitions, into a modelDescription tree."""
    units = {n: u for n, u, _ in INPUTS + OUTPUTS}
    bounds = dict(integer_bounds)
    for name, unit, _, lo, hi in real_parameters:
        units[name] = unit
        bounds[name] = (lo, hi)
    for sv in root.find("ModelVariables"):
        name = sv.get("name")
        typ = sv[0]
        if name in units and units[name] != "1":
            typ.set("unit", units[name])
        lo, hi = bounds.get(name, (None, None))
        if lo is not None:
            typ.set("min", repr(lo) if typ.tag == "Real" else str(lo))
        if hi is not None:
            typ.set("max", repr(hi) if typ.tag == "Real" else str(hi))
    defs = Element("UnitDefinitions")
    for unit_name in sorted({u for u in units.values() if u != "1"}):
        unit = SubElement(defs, "Unit", {"name": unit_name})
        SubElement(unit, "BaseUnit", UNITS[unit_name])
    # UnitDefinitions must follow the CoSimulation element (FMI 2.0 schema order).
    root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
    return root


# -- the life cycle every controller adapter shares ------------------------------
MAX_INPUT = 1e6  # the ten inputs' Euclidean norm beyond this [rad, rad/s, rad/s2] is refused: no rig measures it
MAX_STEP = 1.0  # [s] longest communication step: a sampled-data controller of milliseconds
_INPUT_VALUES = attrgetter(*(name for name, _, _ in INPUTS))


class ControllerSlave(Fmi2Slave):
    """The FMI side every controller adapter shares: fast Real access, the life cycle, the checks of every step,
    the FMU state, and the rule that no Python exception escapes a callback.

    pythonfmu turns an escaped exception into fmi2Fatal, and pythonfmu 0.7 does
    not survive freeing a fatal instance; so a failure is logged as an error
    and the instance refuses its steps (fmi2Discard, the refusal pythonfmu
    lets a Python FMU return) until it is reset.  A subclass provides
    ``REAL_PARAMETERS``, ``INTEGER_BOUNDS``, ``_make_law()`` and
    ``_step(values, step_size)``, which sets the outputs.

    An adapter imports it under the name ``Fmi2Slave`` and declares
    ``class Name(Fmi2Slave):`` literally: pythonfmu's export library finds the
    slave class with a regular expression on that line.
    """

    REAL_PARAMETERS = ()
    INTEGER_BOUNDS = {}

    def _init_state(self) -> None:
        self._law = None  # None until initialised, or after a failure (reason in _init_error)
        self._init_error = None
        self._time = 0.0  # the communication point the next step must start from [s]
        self._stop_time = None

    def _fail(self, message: str) -> None:
        """Log an error and refuse every later step until fmi2Reset."""
        self._law = None
        self._init_error = message
        self.log(message, Fmi2Status.error)

    # -- modelDescription: units, bounds ------------------------------------------
    def to_xml(self, model_options=dict()):
        return add_units_and_bounds(super().to_xml(model_options), self.REAL_PARAMETERS, self.INTEGER_BOUNDS)

    # -- values ---------------------------------------------------------------------
    # pythonfmu's get_real/set_real dispatch every value through a lambda and an
    # isinstance check; on a 1 kHz loop that costs more than a control law.
    # These do the same lookups straight on the instance dictionary.
    def _real_names(self):
        names = self.__dict__.get("_real_by_vr")
        if names is None:
            names = {vr: v.name for vr, v in self.vars.items() if isinstance(v, Real)}
            self._real_by_vr = names
        return names

    def set_real(self, vrs, values):
        names = self._real_names()
        d = self.__dict__
        try:
            for vr, value in zip(vrs, values):
                d[names[vr]] = value
        except KeyError:
            bad = next(vr for vr in vrs if vr not in names)
            self._fail(f"fmi2SetReal: value reference {bad} is not a Real variable; the call was ignored "
                       "from there on and the instance refuses its steps until reset")

    def get_real(self, vrs):
        names = self._real_names()
        d = self.__dict__
        try:
            return [float(d[names[vr]]) for vr in vrs]
        except KeyError:
            bad = next(vr for vr in vrs if vr not in names)
            self._fail(f"fmi2GetReal: value reference {bad} is not a Real variable (read as NaN); "
                       "the instance refuses its steps until reset")
            return [float(d[names[vr]]) if vr in names else math.nan for vr in vrs]

    def _guarded(self, what: str, call, fallback):
        try:
            return call()
        except Exception as exc:  # a wrong type or reference: never fmi2Fatal
            self._fail(f"{what}: {exc}; the instance refuses its steps until reset")
            return fallback

    def get_integer(self, vrs):
        return self._guarded("fmi2GetInteger", lambda: super(ControllerSlave, self).get_integer(vrs), [0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guarded("fmi2GetBoolean", lambda: super(ControllerSlave, self).get_boolean(vrs),
                             [False] * len(vrs))

    def get_string(self, vrs):
        return self._guarded("fmi2GetString", lambda: super(ControllerSlave, self).get_string(vrs), [""] * len(vrs))

    def set_integer(self, vrs, values):
        self._guarded("fmi2SetInteger", lambda: super(ControllerSlave, self).set_integer(vrs, values), None)

    def set_boolean(self, vrs, values):
        self._guarded("fmi2SetBoolean", lambda: super(ControllerSlave, self).set_boolean(vrs, values), None)

    def set_string(self, vrs, values):
        self._guarded("fmi2SetString", lambda: super(ControllerSlave, self).set_string(vrs, values), None)

    # -- life cycle -------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        # pythonfmu 0.7's export library passes the start time only.
        self._time = float(start_time)
        self._stop_time = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        """Build the law from the parameters.  A bad parameter is logged as an
        error and the first step is refused with fmi2Discard."""
        try:
            self._law = self._make_law()
            self._init_error = None
        except Exception as exc:
            self._fail(f"invalid parameter: {exc}")

    def _refusal(self, t: float, h: float):
        """Why a step from ``t`` over ``h`` [s] is refused, or None."""
        if self._law is None:
            return self._init_error or "do_step called before initialization"
        if not (0.0 < h <= MAX_STEP):
            return (f"communication step size {h!r} s refused: it must be > 0 and at most {MAX_STEP:g} s "
                    "(a sampled-data controller)")
        if not math.isfinite(t) or abs(t - self._time) > 1e-9 * max(1.0, abs(self._time)):
            return f"communication point {t!r} s refused: the instance is at {self._time!r} s"
        if self._stop_time is not None and t + h > self._stop_time + 1e-9 * max(1.0, abs(self._stop_time)):
            return f"step to {t + h!r} s refused: it passes the stop time {self._stop_time!r} s"
        return None

    def _refused_inputs(self, t: float, values) -> None:
        """Log which input is not finite or beyond +-MAX_INPUT."""
        bad = [name for (name, _, _), v in zip(INPUTS, values)
               if not isinstance(v, (int, float)) or not abs(v) <= MAX_INPUT]
        self.log(f"input {', '.join(bad) or '(their norm)'} at t = {t:.6g} s is not finite or beyond "
                 f"{MAX_INPUT:g}; step refused, state unchanged", Fmi2Status.error)

    def do_step(self, current_time, step_size):
        # The checks of every step, cheapest first: they run at 1 kHz.
        now = self._time
        if (self._law is None or not 0.0 < step_size <= MAX_STEP
                or not abs(current_time - now) <= 1e-9 * (abs(now) if abs(now) > 1.0 else 1.0)
                or (self._stop_time is not None and self._refusal(current_time, step_size))):
            reason = self._refusal(current_time, step_size) or "step refused"  # _refusal states the same checks
            self.log(reason + "; state unchanged", Fmi2Status.error)
            return False
        values = _INPUT_VALUES(self)
        try:  # one C call: the norm bounds every input, and is inf or NaN when one is
            ok = math.hypot(*values) <= MAX_INPUT
        except TypeError:
            ok = False
        if not ok:
            self._refused_inputs(current_time, values)
            return False
        try:
            self._step(values, step_size)
        except Exception as exc:  # the law's own failure: refuse from here on
            self._fail(f"the control law failed at t = {current_time:.6g} s ({type(exc).__name__}: {exc}); "
                       "the instance refuses its steps until reset")
            return False
        self._time = current_time + step_size
        return True

    # -- FMU state: registered variables plus the law's internal state ------------
    def _get_fmu_state(self):
        try:
            state = {v.name: v.getter() for v in self.vars.values()}
            state["__law__"] = None if self._law is None else self._law.get_state()
            state["__init_error__"] = self._init_error
            state["__time__"] = [self._time, self._stop_time]
            return state
        except Exception as exc:
            self._fail(f"fmi2GetFMUstate: {exc}")
            return {"__law__": None, "__init_error__": self._init_error, "__time__": [self._time, self._stop_time]}

    def _set_fmu_state(self, state):
        try:
            for v in self.vars.values():
                if v.name in state and v.setter is not None:
                    v.setter(state[v.name])
            self._init_error = state.get("__init_error__")
            self._time, self._stop_time = state.get("__time__", [0.0, None])
            law_state = state.get("__law__")
            self._law = None
            if law_state is not None:
                self._law = self._make_law()
                self._law.set_state(law_state)
        except Exception as exc:
            self._fail(f"fmi2SetFMUstate: not a state of this FMU ({exc})")
