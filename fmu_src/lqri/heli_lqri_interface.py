"""HeliLQRI's FMU interface, for both FMI versions: its parameters with
units, ranges and defaults, and how the law :mod:`heli_lqri_law` is made and
stepped.

:class:`LQRIController` is mixed into the FMI 2.0 adapter (``heli_lqri_fmu``,
pythonfmu) and the FMI 3.0 adapter (``heli_lqri_fmu3``, pythonfmu3).  Same
inputs and outputs as HeliController, so a scenario switches controllers
with one key; the outputs it does not have (the observer estimate and the NN
term) read 0.  No FMI import here.
"""

from heli_fmu_common import NOMINAL_NAMES, NOMINAL_PARAMETERS
from heli_lqri_law import LQRILaw, LQRIParameters, Nominal

__all__ = ["LQRIController", "REAL_PARAMETERS", "AUTHOR", "DESCRIPTION"]

REAL_PARAMETERS = (
    ("q_angle", "1/rad2", "LQR weight on each angle error; default: tuned on rig-like plants (scenarios/tuning/lqri_rig.toml)", 1e-12, None),
    ("q_rate", "s2/rad2", "LQR weight on each rate error; default: tuned on rig-like plants (scenarios/tuning/lqri_rig.toml)", 1e-12, None),
    ("q_int", "1/(rad2.s2)", "LQR weight on each integrated angle error; default: tuned on rig-like plants (scenarios/tuning/lqri_rig.toml)", 1e-12, None),
    ("r", "1/V2", "LQR weight on each input voltage; default: tuned on rig-like plants (scenarios/tuning/lqri_rig.toml)", 1e-12, None),
    ("S_max", "V", "Saturation bound of the applied voltages", 1e-12, None),
) + NOMINAL_PARAMETERS
AUTHOR = "heli-cosim"
DESCRIPTION = ("LQR + integral baseline for the 2-DOF helicopter, designed on the linearisation "
               "at theta = 0 from its nominal parameters; same interface as HeliController. Default "
               "weights: the design tuned on rig-like plants by scenarios/tuning/lqri_rig.toml")


class LQRIController:
    """LQR with integral action, gravity feed-forward and anti-windup, over a version's ``ControllerSlave``."""

    REAL_PARAMETERS = REAL_PARAMETERS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # After the slave's __init__: pythonfmu3 sets these to None there.
        self.author = AUTHOR
        self.description = DESCRIPTION
        defaults = LQRIParameters()
        for name, _, _, _, _ in REAL_PARAMETERS:
            source = defaults.nominal if name.endswith("_nom") else defaults
            setattr(self, name, float(getattr(source, name[:-4] if name.endswith("_nom") else name)))
        self._init_state()
        self.register_interface(REAL_PARAMETERS)

    def _make_law(self) -> LQRILaw:
        nominal = Nominal(**{n: getattr(self, n + "_nom") for n in NOMINAL_NAMES})
        return LQRILaw(LQRIParameters(q_angle=self.q_angle, q_rate=self.q_rate, q_int=self.q_int, r=self.r,
                                      S_max=self.S_max, nominal=nominal))

    def _step(self, values, step_size):
        (self.Vp, self.Vy, self.u_pitch, self.u_yaw, self.e_pitch, self.e_yaw) = self._law.step(*values, step_size)
