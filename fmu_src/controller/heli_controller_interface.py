"""HeliController's FMU interface, for both FMI versions: its parameters with
units, ranges and defaults, and how the law :mod:`heli_nn_law` is made and
stepped.

:class:`NNController` is mixed into the FMI 2.0 adapter
(``heli_controller_fmu``, pythonfmu) and the FMI 3.0 adapter
(``heli_controller_fmu3``, pythonfmu3), so both twins declare the same
variables in the same order (the same value references) with the same
defaults, and step the one law.  No FMI import here: the version's slave
(``heli_fmi2_slave`` / ``heli_fmi3_slave``) registers the variables.
"""

from heli_fmu_common import NOMINAL_NAMES, NOMINAL_PARAMETERS
from heli_nn_law import NN_MAX_NODES, PRINTED, AdaptiveNNLaw, LawParameters, NominalModel

__all__ = ["NNController", "REAL_PARAMETERS", "INTEGER_BOUNDS", "AUTHOR", "DESCRIPTION"]


def _tuned(description: str, printed: float) -> str:
    return f"{description}; default: the rig-tuned design (scenarios/tuning/nn_rig.toml), printed: {printed:g}"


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
INTEGER_BOUNDS = {"nn_nodes": (1, NN_MAX_NODES), "nn_seed": (0, None)}
AUTHOR = "heli-cosim"
DESCRIPTION = ("Adaptive RBF neural-network control with disturbance observer and input "
               "saturation for a 2-DOF helicopter (pitch, yaw). Defaults: the design tuned on rig-like plants by "
               "scenarios/tuning/nn_rig.toml; the paper's printed values are scenarios/paper_case1.toml")


class NNController:
    """The adaptive RBF-NN controller with disturbance observer, over a version's ``ControllerSlave``."""

    REAL_PARAMETERS = REAL_PARAMETERS
    INTEGER_BOUNDS = INTEGER_BOUNDS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # After the slave's __init__: pythonfmu3 sets these to None there.
        self.author = AUTHOR
        self.description = DESCRIPTION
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
        self.register_interface(REAL_PARAMETERS, (
            ("boolean", "use_observer", "Use the disturbance observer (18)-(19); off gives the paper's case 2"),
            ("boolean", "use_nn", "Use the RBF NN compensation term and adaptive law (35)"),
            ("integer", "nn_nodes", "Number q of RBF hidden nodes"),
            ("integer", "nn_seed", "Seed of the RBF centre draw (numpy PCG64)")))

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
