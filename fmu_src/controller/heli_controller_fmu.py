"""FMI 2.0 Co-Simulation adapter around :mod:`heli_nn_law` (built with pythonfmu).

Only the FMI surface lives here: variable registration, units, the life cycle
and state capture.  The control law itself is in ``heli_nn_law``.  The module
name is unique on purpose: every pythonfmu FMU in a process shares one
``sys.modules``.
"""

import math
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Boolean, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from heli_nn_law import AdaptiveNNLaw, LawParameters, NominalModel

_NOMINAL_NAMES = ("Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy", "g")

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

# name, unit, description, min, max.  FMI min is inclusive: "must be > 0" is
# declared as min = 1e-12 (the law itself rejects 0 exactly).
REAL_PARAMETERS = (
    ("k1_pitch", "1/s", "Virtual-control gain k1 (pitch), eq. (29)", 1e-12, None),
    ("k1_yaw", "1/s", "Virtual-control gain k1 (yaw), eq. (29)", 1e-12, None),
    ("k2_pitch", "1/s", "Control gain k2 (pitch), eq. (34)", 1e-12, None),
    ("k2_yaw", "1/s", "Control gain k2 (yaw), eq. (34)", 1e-12, None),
    ("gamma", "1", "Regularisation gamma of P P^T + gamma I, eq. (9)", 1e-12, None),
    ("F_pitch", "1/s", "Observer / NN scaling F (pitch), eqs. (10), (18)", 1e-12, None),
    ("F_yaw", "1/s", "Observer / NN scaling F (yaw), eqs. (10), (18)", 1e-12, None),
    ("Gamma_w", "1", "Adaptation gain Gamma_w (times identity), eq. (35)", 1e-12, None),
    ("sigma_1", "1", "Sigma-modification sigma_1, eq. (35)", 1e-12, None),
    ("S_max", "V", "Saturation bound S_max, eq. (8)", 1e-12, None),
    ("nn_width", "1", "Common Gaussian width b_j of every RBF node (scaled inputs), eq. (13)", 1e-12, None),
    ("nn_scale_angle", "rad", "NN input scaling of angles and references", 1e-12, None),
    ("nn_scale_rate", "rad/s", "NN input scaling of rates and reference rates", 1e-12, None),
    ("nn_scale_u", "V", "NN input scaling of the previous control u", 1e-12, None),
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
}


class HeliController(Fmi2Slave):
    """Adaptive RBF-NN controller with disturbance observer for the 2-DOF helicopter."""

    author = "heli-cosim"
    description = ("Adaptive RBF neural-network control with disturbance observer and input "
                   "saturation for a 2-DOF helicopter (pitch, yaw)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = LawParameters()
        for name, _, _ in INPUTS + OUTPUTS:
            setattr(self, name, 0.0)
        for name, _, _, _, _ in REAL_PARAMETERS:
            if name.endswith("_nom"):
                setattr(self, name, float(getattr(defaults.nominal, name[:-4])))
            else:
                setattr(self, name, float(getattr(defaults, name)))
        self.use_observer = defaults.use_observer
        self.use_nn = defaults.use_nn
        self.nn_nodes = defaults.nn_nodes
        self.nn_seed = defaults.nn_seed

        self._law = None
        self._init_error = None

        for name, _, desc in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        description=desc))
        for name, _, desc in OUTPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, description=desc))
        for name, _, desc, _, _ in REAL_PARAMETERS:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=desc))
        self.register_variable(Boolean("use_observer", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="Use the disturbance observer (18)-(19); off gives the paper's case 2"))
        self.register_variable(Boolean("use_nn", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="Use the RBF NN compensation term and adaptive law (35)"))
        self.register_variable(Integer("nn_nodes", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="Number q of RBF hidden nodes"))
        self.register_variable(Integer("nn_seed", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="Seed of the RBF centre draw (numpy PCG64)"))

    # -- fast Real access ----------------------------------------------------
    # pythonfmu's get_real/set_real dispatch every value through a lambda and an
    # isinstance check; on a 1 kHz loop that costs more than the control law.
    # These do the same lookups (same errors for unknown or non-Real references)
    # straight on the instance dictionary.
    def _real_names(self):
        names = self.__dict__.get("_real_by_vr")
        if names is None:
            names = {vr: v.name for vr, v in self.vars.items() if isinstance(v, Real)}
            self._real_by_vr = names
        return names

    def set_real(self, vrs, values):
        names = self._real_names()
        d = self.__dict__
        for vr, value in zip(vrs, values):
            name = names.get(vr)
            if name is None:
                raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
            d[name] = value

    def get_real(self, vrs):
        names = self._real_names()
        d = self.__dict__
        try:
            return [float(d[names[vr]]) for vr in vrs]
        except KeyError:
            bad = next(vr for vr in vrs if vr not in names)
            raise TypeError(f"Variable with valueReference={bad} is not of type Real!") from None

    # -- modelDescription: units, bounds ------------------------------------
    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        units = {n: u for n, u, _ in INPUTS + OUTPUTS}
        bounds = {}
        for name, unit, _, lo, hi in REAL_PARAMETERS:
            units[name] = unit
            bounds[name] = (lo, hi)
        bounds["nn_nodes"] = (1, 100000)
        bounds["nn_seed"] = (0, None)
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

    # -- life cycle ---------------------------------------------------------
    def _parameters(self) -> LawParameters:
        nominal = NominalModel(**{n: getattr(self, n + "_nom") for n in _NOMINAL_NAMES})
        kwargs = {name: getattr(self, name) for name, _, _, _, _ in REAL_PARAMETERS
                  if not name.endswith("_nom")}
        return LawParameters(use_observer=bool(self.use_observer), use_nn=bool(self.use_nn),
                             nn_nodes=int(self.nn_nodes), nn_seed=int(self.nn_seed),
                             nominal=nominal, **kwargs)

    def exit_initialization_mode(self):
        # A bad parameter must not kill the host (an exception here is fmi2Fatal):
        # log it as an error and refuse the first step with fmi2Discard instead.
        try:
            self._law = AdaptiveNNLaw(self._parameters())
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
        out = law.step(*values, step_size)
        (self.Vp, self.Vy, self.u_pitch, self.u_yaw, self.e_pitch, self.e_yaw,
         self.xi_hat_pitch, self.xi_hat_yaw, self.nn_pitch, self.nn_yaw) = out
        return True

    # -- FMU state: registered variables plus the law's internal state ----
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
        if law_state is None:
            self._law = None
        else:
            self._law = AdaptiveNNLaw(self._parameters())
            self._law.set_state(law_state)
