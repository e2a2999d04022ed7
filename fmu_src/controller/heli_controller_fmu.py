"""FMI 2.0 Co-Simulation adapter around :mod:`heli_nn_law` (built with pythonfmu).

Only the FMI surface lives here: the variables and how the law is made and
stepped; the life cycle, the checks and the state capture are
``heli_fmu_common.ControllerSlave``.  The control law itself is in ``heli_nn_law``.  The module
name is unique on purpose: every pythonfmu FMU in a process shares one
``sys.modules``.
"""

from pythonfmu import Fmi2Causality, Fmi2Variability, Boolean, Integer

# ControllerSlave under the name pythonfmu's export library looks for (see its docstring).
from heli_fmu_common import ControllerSlave as Fmi2Slave
from heli_fmu_common import NOMINAL_NAMES, NOMINAL_PARAMETERS, register_interface
from heli_nn_law import PRINTED, AdaptiveNNLaw, LawParameters, NominalModel


def _tuned(description: str, printed: float) -> str:
    return f"{description}; default: the tuned design (scenarios/tuning/nn_robust.toml), printed: {printed:g}"


# name, unit, description, min, max; then the nominal model.
REAL_PARAMETERS = (
    ("k1_pitch", "1/s", _tuned("Virtual-control gain k1 (pitch), eq. (29)", PRINTED["k1_pitch"]), 1e-12, None),
    ("k1_yaw", "1/s", _tuned("Virtual-control gain k1 (yaw), eq. (29)", PRINTED["k1_yaw"]), 1e-12, None),
    ("k2_pitch", "1/s", _tuned("Control gain k2 (pitch), eq. (34)", PRINTED["k2_pitch"]), 1e-12, None),
    ("k2_yaw", "1/s", _tuned("Control gain k2 (yaw), eq. (34)", PRINTED["k2_yaw"]), 1e-12, None),
    ("gamma", "1", _tuned("Regularisation gamma of P P^T + gamma I, eq. (9)", PRINTED["gamma"]), 1e-12, None),
    ("F_pitch", "1/s", _tuned("Observer / NN scaling F (pitch), eqs. (10), (18)", PRINTED["F_pitch"]), 1e-12, None),
    ("F_yaw", "1/s", _tuned("Observer / NN scaling F (yaw), eqs. (10), (18)", PRINTED["F_yaw"]), 1e-12, None),
    ("Gamma_w", "1", _tuned("Adaptation gain Gamma_w (times identity), eq. (35)", PRINTED["Gamma_w"]), 1e-12, None),
    ("sigma_1", "1", _tuned("Sigma-modification sigma_1, eq. (35)", PRINTED["sigma_1"]), 1e-12, None),
    ("S_max", "V", "Saturation bound S_max, eq. (8)", 1e-12, None),
    ("nn_width", "1", "Common Gaussian width b_j of every RBF node (scaled inputs), eq. (13)", 1e-12, None),
    ("nn_scale_angle", "rad", "NN input scaling of angles and references", 1e-12, None),
    ("nn_scale_rate", "rad/s", "NN input scaling of rates and reference rates", 1e-12, None),
    ("nn_scale_u", "V", "NN input scaling of the previous control u", 1e-12, None),
) + NOMINAL_PARAMETERS


class HeliController(Fmi2Slave):
    """Adaptive RBF-NN controller with disturbance observer for the 2-DOF helicopter."""

    author = "heli-cosim"
    description = ("Adaptive RBF neural-network control with disturbance observer and input "
                   "saturation for a 2-DOF helicopter (pitch, yaw). Defaults: the robust design tuned by "
                   "scenarios/tuning/nn_robust.toml; the paper's printed values are scenarios/paper_case1.toml")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = LawParameters()
        for name, _, _, _, _ in REAL_PARAMETERS:
            if name.endswith("_nom"):
                setattr(self, name, float(getattr(defaults.nominal, name[:-4])))
            else:
                setattr(self, name, float(getattr(defaults, name)))
        self.use_observer = defaults.use_observer
        self.use_nn = defaults.use_nn
        self.nn_nodes = defaults.nn_nodes
        self.nn_seed = defaults.nn_seed

        self._init_state()
        register_interface(self, REAL_PARAMETERS)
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

    REAL_PARAMETERS = REAL_PARAMETERS
    INTEGER_BOUNDS = {"nn_nodes": (1, 100000), "nn_seed": (0, None)}

    def _make_law(self) -> AdaptiveNNLaw:
        nominal = NominalModel(**{n: getattr(self, n + "_nom") for n in NOMINAL_NAMES})
        kwargs = {name: getattr(self, name) for name, _, _, _, _ in REAL_PARAMETERS
                  if not name.endswith("_nom")}
        return AdaptiveNNLaw(LawParameters(use_observer=bool(self.use_observer), use_nn=bool(self.use_nn),
                                           nn_nodes=int(self.nn_nodes), nn_seed=int(self.nn_seed),
                                           nominal=nominal, **kwargs))

    def _step(self, values, step_size):
        (self.Vp, self.Vy, self.u_pitch, self.u_yaw, self.e_pitch, self.e_yaw,
         self.xi_hat_pitch, self.xi_hat_yaw, self.nn_pitch, self.nn_yaw) = self._law.step(*values, step_size)
