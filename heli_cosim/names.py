"""The names that form the contract between the FMUs and everything outside
them: which FMUs exist, and the variables the master connects.

One place for each: the build, the scenario validator, the master, the SSP
export and the sweep workers all read these tuples.
"""

from __future__ import annotations

__all__ = ["PLANT_FMU", "SIGNALS_FMU", "C_TWINS", "PYTHON_CONTROLLERS", "IMPLEMENTATIONS", "STUDY_IMPLEMENTATION",
           "implementation_of",
           "twin_of", "CONTROLLER_FMUS", "DEFAULT_CONTROLLER", "FMU_NAMES", "AXES", "ANGLES",
           "PLANT_INPUTS", "PLANT_OUTPUTS", "VOLTAGES", "DISTURBANCE_INPUTS", "REFERENCE_SIGNALS",
           "CONTROLLER_INPUTS", "CONTROLLER_OUTPUTS", "COLUMNS", "PHYSICAL_PARAMETERS", "TABLE1_PARAMETERS",
           "SHARED_CONTROLLER_PARAMETERS", "S_MAX", "FMI_VERSIONS", "FMI_CHOICES", "DEFAULT_FMI_VERSION",
           "reference_channel"]

PLANT_FMU = "HeliPlant"
SIGNALS_FMU = "HeliSignals"
# Each controller exists as a pythonfmu FMU (the readable reference) and as its C twin
# (the same variables and law, no Python inside).
C_TWINS = {"HeliController": "HeliControllerC", "HeliLQRI": "HeliLQRIC"}
PYTHON_CONTROLLERS = tuple(C_TWINS)
CONTROLLER_FMUS = PYTHON_CONTROLLERS + tuple(C_TWINS.values())  # interchangeable: the same inputs and outputs
DEFAULT_CONTROLLER = CONTROLLER_FMUS[0]
FMU_NAMES = (PLANT_FMU, "HeliController", SIGNALS_FMU, "HeliLQRI", "HeliControllerC", "HeliLQRIC")  # build order
IMPLEMENTATIONS = ("python", "c")  # which twin of a controller runs
# What sweeps and tunes run unless told (--impl): the C twins give the same results
# (within 1e-9, tests/test_c_twins.py) at a fraction of the time (bench/results_c_twins.md).
STUDY_IMPLEMENTATION = "c"
# Every FMU exists as an FMI 2.0 and an FMI 3.0 twin (same names, variables and numbers);
# a run, a sweep or a tune runs one of the two sets.
FMI_VERSIONS = (2, 3)
FMI_CHOICES = tuple(str(v) for v in FMI_VERSIONS) + ("both",)  # what build's --fmi accepts
DEFAULT_FMI_VERSION = 2

AXES = ("pitch", "yaw")  # the helicopter's two degrees of freedom
ANGLES = ("theta", "phi")  # their angles, in the same order

VOLTAGES = ("Vp", "Vy")  # [V] the applied motor voltages: the controller's first outputs, the plant's first inputs
DISTURBANCE_INPUTS = ("d_pitch", "d_yaw")  # [rad/s2] the external disturbance d(t) of (4)
PLANT_INPUTS = VOLTAGES + DISTURBANCE_INPUTS
PLANT_OUTPUTS = ("theta", "phi", "theta_dot", "phi_dot")  # [rad, rad, rad/s, rad/s]
REFERENCE_SIGNALS = ("theta_ref", "phi_ref", "theta_ref_dot", "phi_ref_dot",
                     "theta_ref_ddot", "phi_ref_ddot")  # [rad, rad, rad/s, rad/s, rad/s2, rad/s2]
CONTROLLER_INPUTS = PLANT_OUTPUTS + REFERENCE_SIGNALS
CONTROLLER_OUTPUTS = ("Vp", "Vy", "u_pitch", "u_yaw", "e_pitch", "e_yaw",
                      "xi_hat_pitch", "xi_hat_yaw", "nn_pitch", "nn_yaw")

# A recorded row of a run: time, what the controller was given, the disturbance, what it answered.
COLUMNS = ("time",) + CONTROLLER_INPUTS + DISTURBANCE_INPUTS + CONTROLLER_OUTPUTS

# Paper Table 1's physical parameters, as the plant FMU and the controllers' nominal models
# (``<name>_nom``) name them; with g, the nominal model of fmu_src/common/heli_nominal.py
# (a test holds the two equal: the FMUs cannot import this package).
PHYSICAL_PARAMETERS = ("Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy")
TABLE1_PARAMETERS = PHYSICAL_PARAMETERS + ("g",)
S_MAX = "S_max"  # the controllers' saturation bound [V]; its value is the FMU's declaration, never written here
# Controller parameters that every controller FMU declares, so they carry over when a
# scenario is derived for another controller.
SHARED_CONTROLLER_PARAMETERS = (S_MAX,) + tuple(f"{n}_nom" for n in TABLE1_PARAMETERS)


def reference_channel(name: str):
    """``(axis index, derivative order)`` of a reference input: ``phi_ref_dot`` -> (1, 1)."""
    angle, _, order = name.partition("_ref")
    return ANGLES.index(angle), {"": 0, "_dot": 1, "_ddot": 2}[order]


def implementation_of(controller: str) -> str:
    """"c" for a C twin, "python" for a pythonfmu controller."""
    return "c" if controller in C_TWINS.values() else "python"


def twin_of(controller: str, implementation: str) -> str:
    """The controller FMU of ``implementation`` ("python" or "c") with the law of ``controller``:
    ``twin_of("HeliLQRI", "c") == "HeliLQRIC"``."""
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {', '.join(IMPLEMENTATIONS)}, got {implementation!r}")
    python = next((p for p, c in C_TWINS.items() if controller in (p, c)), None)
    if python is None:
        raise ValueError(f"{controller!r} is not a controller FMU ({', '.join(CONTROLLER_FMUS)})")
    return C_TWINS[python] if implementation == "c" else python
