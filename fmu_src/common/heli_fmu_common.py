"""What every heli-cosim Python controller FMU shares: the interface (the
names are a contract: a scenario switches controllers with one key), units,
fast Real access and the modelDescription post-processing.

This module is shipped inside each controller FMU.  Every copy is built from
this one file, so FMUs sharing one interpreter (one ``sys.modules``) also
share one identical module.  No FMI import beyond pythonfmu's variables.
"""

import math
from operator import attrgetter
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Variability, Real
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


# pythonfmu's get_real/set_real dispatch every value through a lambda and an
# isinstance check; on a 1 kHz loop that costs more than a control law.  These
# do the same lookups (the same errors for unknown or non-Real references)
# straight on the instance dictionary.
def _real_names(slave):
    names = slave.__dict__.get("_real_by_vr")
    if names is None:
        names = {vr: v.name for vr, v in slave.vars.items() if isinstance(v, Real)}
        slave._real_by_vr = names
    return names


def fast_set_real(slave, vrs, values) -> None:
    names = _real_names(slave)
    d = slave.__dict__
    for vr, value in zip(vrs, values):
        name = names.get(vr)
        if name is None:
            raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
        d[name] = value


def fast_get_real(slave, vrs):
    names = _real_names(slave)
    d = slave.__dict__
    try:
        return [float(d[names[vr]]) for vr in vrs]
    except KeyError:
        bad = next(vr for vr in vrs if vr not in names)
        raise TypeError(f"Variable with valueReference={bad} is not of type Real!") from None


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
# Each adapter holds its law in ``_law`` (None until initialised, or when a
# parameter was refused, with the reason in ``_init_error``).

def create_law(slave, make_law) -> None:
    """At exit_initialization_mode: build the law from the parameters.  A bad
    parameter must not kill the host (an exception here is fmi2Fatal): it is
    logged as an error and the first step is refused with fmi2Discard."""
    try:
        slave._law = make_law()
        slave._init_error = None
    except ValueError as exc:
        slave._law = None
        slave._init_error = f"invalid parameter: {exc}"
        slave.log(slave._init_error, Fmi2Status.error)


_INPUT_VALUES = attrgetter(*(name for name, _, _ in INPUTS))


def step_inputs(slave, current_time):
    """The ten input values for a step, or None (logged; do_step then returns
    False = fmi2Discard) when the law is missing or an input is not finite."""
    if slave._law is None:
        slave.log(slave._init_error or "do_step called before initialization", Fmi2Status.error)
        return None
    values = _INPUT_VALUES(slave)
    if math.isfinite(math.fsum(values)):
        return values
    bad = [name for (name, _, _), v in zip(INPUTS, values) if not math.isfinite(v)]
    slave.log(f"non-finite input {', '.join(bad) or 'sum'} at t = {current_time:.6g} s; "
              "step refused, state unchanged", Fmi2Status.error)
    return None


def get_fmu_state(slave) -> dict:
    """Registered variables plus the law's internal state (JSON-serialisable)."""
    state = {v.name: v.getter() for v in slave.vars.values()}
    state["__law__"] = None if slave._law is None else slave._law.get_state()
    state["__init_error__"] = slave._init_error
    return state


def set_fmu_state(slave, state: dict, make_law) -> None:
    for v in slave.vars.values():
        if v.name in state and v.setter is not None:
            v.setter(state[v.name])
    slave._init_error = state.get("__init_error__")
    law_state = state.get("__law__")
    slave._law = None
    if law_state is not None:
        slave._law = make_law()
        slave._law.set_state(law_state)
