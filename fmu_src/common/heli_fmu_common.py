"""What every heli-cosim Python controller FMU shares, whatever its FMI
version: the interface (the names are a contract: a scenario switches
controllers with one key), units, the modelDescription post-processing, and
:class:`ControllerCore`, the life cycle with fast Float access, the checks
of every call, the refusals and the FMU state.

The FMI 2.0 and FMI 3.0 slaves (``heli_fmi2_slave``, ``heli_fmi3_slave``)
mix :class:`ControllerCore` into pythonfmu's ``Fmi2Slave`` and pythonfmu3's
``Fmi3Slave``; they only name their FMI version's variable classes, status
codes and functions.  So the two twins of a controller refuse the same calls
for the same reasons and keep the same state.

This module is shipped inside each controller FMU, of either version.  Every
copy is built from this one file, so FMUs sharing one interpreter (one
``sys.modules``, FMI 2.0 and FMI 3.0 twins alike) also share one identical
module.  It imports neither pythonfmu nor pythonfmu3: an FMI 3.0 FMU carries
only pythonfmu3, an FMI 2.0 FMU only pythonfmu.
"""

import json
import math
from operator import attrgetter
from xml.etree.ElementTree import Element, SubElement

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
NOMINAL_NAMES = tuple(name[:-len("_nom")] for name, *_ in NOMINAL_PARAMETERS)  # Jp ... g, in Table 1's order

UNITS = {
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
    "s": {"s": "1"},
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

# The element holding a Real's attributes, by FMI version: FMI 2.0 nests it in
# a ScalarVariable, FMI 3.0 names the variable after its type.
_REAL_TAG = {2: "Real", 3: "Float64"}


def add_units_and_bounds(root: Element, real_parameters, integer_bounds, fmi_version: int = 2) -> Element:
    """Write the units, min and max pythonfmu and pythonfmu3 do not write, and
    the UnitDefinitions, into a modelDescription tree of ``fmi_version``."""
    units = {n: u for n, u, _ in INPUTS + OUTPUTS}
    if fmi_version == 3:
        units["time"] = "s"  # the independent variable FMI 3.0 requires
    bounds = dict(integer_bounds)
    for name, unit, _, lo, hi in real_parameters:
        units[name] = unit
        bounds[name] = (lo, hi)
    real_tag = _REAL_TAG[fmi_version]
    for sv in root.find("ModelVariables"):
        name = sv.get("name")
        typ = sv[0] if fmi_version == 2 else sv
        if name in units and units[name] != "1":
            typ.set("unit", units[name])
        lo, hi = bounds.get(name, (None, None))
        if lo is not None:
            typ.set("min", repr(lo) if typ.tag == real_tag else str(lo))
        if hi is not None:
            typ.set("max", repr(hi) if typ.tag == real_tag else str(hi))
    defs = Element("UnitDefinitions")
    for unit_name in sorted({u for u in units.values() if u != "1"}):
        unit = SubElement(defs, "Unit", {"name": unit_name})
        SubElement(unit, "BaseUnit", UNITS[unit_name])
    # UnitDefinitions must follow the CoSimulation element (the schema order of both versions).
    root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
    return root


# -- the life cycle every controller adapter shares ------------------------------
MAX_INPUT = 1e6  # the ten inputs' Euclidean norm beyond this [rad, rad/s, rad/s2] is refused: no rig measures it
MAX_STEP = 1.0  # [s] longest communication step: a sampled-data controller of milliseconds
_INPUT_VALUES = attrgetter(*(name for name, _, _ in INPUTS))


class ControllerCore:
    """The FMI side every controller adapter shares, in both FMI versions: fast
    Float access, the life cycle, the checks of every step, the FMU state, and
    the rule that no Python exception escapes a callback.

    pythonfmu and pythonfmu3 turn an escaped exception into a fatal status, and
    pythonfmu 0.7 does not survive freeing a fatal instance; so a failure is
    logged as an error and the instance refuses its steps (Discard, the
    refusal a Python FMU can return) until it is reset.  Every message goes
    through the slave's ``log``, which passes it in the form the version's
    logger takes (the FMI 2.0 slave doubles '%': there it is a printf format).

    The version's slave (``heli_fmi2_slave.ControllerSlave``,
    ``heli_fmi3_slave.ControllerSlave``) provides ``ERROR`` (its error
    status), ``FN`` (its FMI function names, for the messages),
    ``REAL_CLASS`` and ``REAL_TYPE`` (its Real variable class and type name)
    and ``_register_variable(kind, name, causality, description)``.  A controller
    provides ``REAL_PARAMETERS``, ``INTEGER_BOUNDS``, ``_make_law()`` and
    ``_step(values, step_size)``, which sets the outputs.
    """

    REAL_PARAMETERS = ()
    INTEGER_BOUNDS = {}
    ERROR = 3  # both versions' error status; each slave names its own enum member
    FN = {}
    REAL_CLASS = None
    REAL_TYPE = "Real"

    def _init_state(self) -> None:
        self._law = None  # None until initialised, or after a failure (reason in _init_error)
        self._init_error = None
        # The communication point the next step must start from [s]; None until the
        # first step when the host gives no start time (pythonfmu3 passes none).
        self._time = None
        self._stop_time = None
        self.time = 0.0  # [s] FMI 3.0's independent variable: the last communication point

    def _fail(self, message: str) -> None:
        """Log an error and refuse every later step until reset."""
        self._law = None
        self._init_error = message
        self.log(message, self.ERROR)

    def register_interface(self, real_parameters, other_parameters=()) -> None:
        """Create the attributes and register the inputs, outputs and Real
        parameters (``(name, unit, description, min, max)`` rows; their
        attributes must already hold the defaults), then ``other_parameters``
        (``(kind, name, description)``, kind "integer" or "boolean"), then the
        version's independent variable, if it declares one.  The order is the
        value references' (the same in both FMI versions)."""
        for name, _, desc in INPUTS + OUTPUTS:
            setattr(self, name, 0.0)
        for name, _, desc in INPUTS:
            self._register_variable("real", name, "input", desc)
        for name, _, desc in OUTPUTS:
            self._register_variable("real", name, "output", desc)
        for name, _, desc, _, _ in real_parameters:
            self._register_variable("real", name, "parameter", desc)
        for kind, name, desc in other_parameters:
            self._register_variable(kind, name, "parameter", desc)
        self._register_independent()

    def _register_independent(self) -> None:
        """FMI 2.0 declares no independent variable; the FMI 3.0 slave registers ``time``."""

    # -- values ---------------------------------------------------------------------
    # pythonfmu's getters and setters dispatch every value through a lambda and an
    # isinstance check; on a 1 kHz loop that costs more than a control law.
    # These do the same lookups straight on the instance dictionary.
    def _real_names(self):
        names = self.__dict__.get("_real_by_vr")
        if names is None:
            names = {vr: v.name for vr, v in self.vars.items() if isinstance(v, self.REAL_CLASS)}
            self._real_by_vr = names
        return names

    def _set_reals(self, vrs, values):
        names = self._real_names()
        d = self.__dict__
        try:
            for vr, value in zip(vrs, values):
                d[names[vr]] = value
        except KeyError:
            bad = next(vr for vr in vrs if vr not in names)
            self._fail(f"{self.FN['set_real']}: value reference {bad} is not a {self.REAL_TYPE} variable; the call "
                       "was ignored from there on and the instance refuses its steps until reset")

    def _get_reals(self, vrs):
        names = self._real_names()
        d = self.__dict__
        try:
            return [float(d[names[vr]]) for vr in vrs]
        except KeyError:
            bad = next(vr for vr in vrs if vr not in names)
            self._fail(f"{self.FN['get_real']}: value reference {bad} is not a {self.REAL_TYPE} variable (read as "
                       "NaN); the instance refuses its steps until reset")
            return [float(d[names[vr]]) if vr in names else math.nan for vr in vrs]

    def _guarded(self, what: str, call, fallback):
        try:
            return call()
        except Exception as exc:  # a wrong type or reference: never a fatal status
            self._fail(f"{what}: {exc}; the instance refuses its steps until reset")
            return fallback

    # -- life cycle -------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        # pythonfmu 0.7's export library passes the start and the stop time (FMI 2.0);
        # pythonfmu3 0.3.4 never calls this (its fmi3EnterInitializationMode drops
        # the times), so there the first step sets the time base.
        self._time = float(start_time)
        self._stop_time = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        """Build the law from the parameters.  A bad parameter is logged as an
        error and the first step is refused with Discard."""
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
        now = t if self._time is None else self._time
        if not math.isfinite(t) or abs(t - now) > 1e-9 * max(1.0, abs(now)):
            return f"communication point {t!r} s refused: the instance is at {now!r} s"
        if self._stop_time is not None and t + h > self._stop_time + 1e-9 * max(1.0, abs(self._stop_time)):
            return f"step to {t + h!r} s refused: it passes the stop time {self._stop_time!r} s"
        return None

    def _refused_inputs(self, t: float, values) -> None:
        """Log which input is not finite or beyond +-MAX_INPUT."""
        bad = [name for (name, _, _), v in zip(INPUTS, values)
               if not isinstance(v, (int, float)) or not abs(v) <= MAX_INPUT]
        self.log(f"input {', '.join(bad) or '(their norm)'} at t = {t:.6g} s is not finite or beyond "
                 f"{MAX_INPUT:g}; step refused, state unchanged", self.ERROR)

    def do_step(self, current_time, step_size):
        # The checks of every step, cheapest first: they run at 1 kHz.
        now = self._time
        if now is None:  # the first step sets the time base; a NaN fails the check below
            now = current_time
        if (self._law is None or not 0.0 < step_size <= MAX_STEP
                or not abs(current_time - now) <= 1e-9 * (abs(now) if abs(now) > 1.0 else 1.0)
                or (self._stop_time is not None and self._refusal(current_time, step_size))):
            reason = self._refusal(current_time, step_size) or "step refused"  # _refusal states the same checks
            self.log(reason + "; state unchanged", self.ERROR)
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
        self.time = self._time = current_time + step_size
        return True

    # -- FMU state: registered variables plus the law's internal state ------------
    def _get_fmu_state(self):
        try:
            state = {v.name: v.getter() for v in self.vars.values()}
            state["__law__"] = None if self._law is None else self._law.get_state()
            state["__init_error__"] = self._init_error
            state["__time__"] = [self._time, self._stop_time]
            state["__owner__"] = self._state_owner()
            return state
        except Exception as exc:
            self._fail(f"{self.FN['get_state']}: {exc}")
            return {"__law__": None, "__init_error__": self._init_error, "__time__": [self._time, self._stop_time],
                    "__owner__": self._state_owner()}

    def _state_owner(self):
        """Which FMU a state belongs to: the model and its FMI version's functions."""
        return [type(self).__name__, self.FN.get("get_state", "")]

    def _state_problem(self, state):
        """Why ``state`` is not a whole state of this FMU, or None (checked before any of it is applied)."""
        if not isinstance(state, dict):
            return "not a state object"
        if "__invalid__" in state:
            return state["__invalid__"]
        owner = state.get("__owner__")
        if owner != self._state_owner():
            return (f"a state of {owner[0]} ({owner[1]})" if isinstance(owner, list) and len(owner) == 2
                    else "a state without its owner (empty, cut off or not written by this FMU)")
        missing = [v.name for v in self.vars.values() if v.setter is not None and v.name not in state]
        if missing:
            return f"{len(missing)} variables missing, {missing[0]} first"
        times = state.get("__time__")
        if not isinstance(times, list) or len(times) != 2:
            return "no valid time"
        if not (state.get("__law__") is None or isinstance(state["__law__"], dict)):
            return "no valid law state"
        return None

    def _set_fmu_state(self, state):
        # pythonfmu and pythonfmu3 ignore what this returns and turn an exception into a fatal
        # error (the instance is lost): a state that is not this FMU's is refused by an error
        # logged at once (the host sees it in this call's messages) and by every later step.
        try:
            problem = self._state_problem(state)
            if problem:
                raise ValueError(problem)
            for v in self.vars.values():
                if v.name in state and v.setter is not None:
                    v.setter(state[v.name])
            self._init_error = state.get("__init_error__")
            self._time, self._stop_time = state.get("__time__", [None, None])
            law_state = state.get("__law__")
            self._law = None
            if law_state is not None:
                self._law = self._make_law()
                self._law.set_state(law_state)
        except Exception as exc:
            self._fail(f"{self.FN['set_state']}: not a state of this FMU ({exc})")

    # A serialized state is JSON (pythonfmu's format).  Bytes that are not a state
    # become a marker that _set_fmu_state refuses, instead of an escaped exception.
    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        try:
            return json.loads(state.decode("utf-8"))
        except Exception as exc:
            return {"__invalid__": f"the serialized state does not decode ({type(exc).__name__})"}
