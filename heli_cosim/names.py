"""The names that form the contract between the FMUs and everything outside
them: which FMUs exist, and the variables the master connects.

One place for each: the build, the scenario validator, the master, the SSP
export and the sweep workers all read these tuples.
"""

from __future__ import annotations

__all__ = ["PLANT_FMU", "SIGNALS_FMU", "CONTROLLER_FMUS", "DEFAULT_CONTROLLER", "FMU_NAMES",
           "PLANT_INPUTS", "PLANT_OUTPUTS", "REFERENCE_SIGNALS", "CONTROLLER_INPUTS", "CONTROLLER_OUTPUTS"]

PLANT_FMU = "HeliPlant"
SIGNALS_FMU = "HeliSignals"
CONTROLLER_FMUS = ("HeliController", "HeliLQRI")  # interchangeable: the same inputs and outputs
DEFAULT_CONTROLLER = CONTROLLER_FMUS[0]
FMU_NAMES = (PLANT_FMU, "HeliController", SIGNALS_FMU, "HeliLQRI")  # build order

PLANT_INPUTS = ("Vp", "Vy", "d_pitch", "d_yaw")  # [V, V, rad/s2, rad/s2]
PLANT_OUTPUTS = ("theta", "phi", "theta_dot", "phi_dot")  # [rad, rad, rad/s, rad/s]
REFERENCE_SIGNALS = ("theta_ref", "phi_ref", "theta_ref_dot", "phi_ref_dot",
                     "theta_ref_ddot", "phi_ref_ddot")  # [rad, rad, rad/s, rad/s, rad/s2, rad/s2]
CONTROLLER_INPUTS = PLANT_OUTPUTS + REFERENCE_SIGNALS
CONTROLLER_OUTPUTS = ("Vp", "Vy", "u_pitch", "u_yaw", "e_pitch", "e_yaw",
                      "xi_hat_pitch", "xi_hat_yaw", "nn_pitch", "nn_yaw")
