"""An identification experiment: a scenario that runs the current design in
closed loop (the pitch is open-loop unstable above horizontal) on references
that sweep both angles with multisines, within the pitch stops and a voltage
budget.

Why through the references: a scenario connects the controller's voltages to
the plant directly, with nothing in between, so a dither cannot be added to
the voltages themselves; and the disturbance inputs act on the accelerations,
which a real rig does not log (a fit would have to explain them away).  The
highest, smallest terms of each multisine make the loop's voltages dither
(the controller's feedforward and feedback turn a 2 Hz, 0.3 deg wiggle of the
reference into a few volts of fast voltage), and the low, large ones sweep the
angles across the range where gravity and the couplings change.

The voltage budget is kept with the nominal model: the voltages that the
references would take through (1)-(2) of the controller's nominal model (an
inverse-dynamics check, without any FMU) are kept under ``budget`` x S_max by
shrinking the references' moving part.  Nothing here runs or writes files.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ..errors import InputError
from ..names import PHYSICAL_PARAMETERS

__all__ = ["experiment", "reference_voltages", "PITCH_OMEGAS", "YAW_OMEGAS"]

PITCH_OMEGAS = (0.31, 0.73, 1.7, 3.9, 8.3, 15.0)  # [rad/s] no two share a low harmonic over a minute
YAW_OMEGAS = (0.23, 0.57, 1.3, 2.9, 6.7, 13.0)  # [rad/s]
DEFAULT_S_MAX = 24.0  # [V] the controllers' default saturation bound


def _terms(omegas, span: float, rng) -> list:
    """Multisine terms summing to at most ``span`` [rad], amplitude falling as omega^-0.75 (the high terms are
    the dither), phases 0 or pi so that the reference starts at 0 with the rates partly cancelling."""
    weights = np.array(omegas) ** -0.75
    amps = span * weights / weights.sum()
    phases = rng.choice([0.0, math.pi], size=len(omegas))
    return [{"amplitude": float(a), "omega": float(w), "phase": float(p)} for a, w, p in zip(amps, omegas, phases)]


def _multisine(terms, t, offset=0.0):
    y, dy, ddy = np.full_like(t, offset), np.zeros_like(t), np.zeros_like(t)
    for term in terms:
        a, w, p = term["amplitude"], term["omega"], term["phase"]
        y += a * np.sin(w * t + p)
        dy += a * w * np.cos(w * t + p)
        ddy -= a * w * w * np.sin(w * t + p)
    return y, dy, ddy


def reference_voltages(model: Mapping[str, float], pitch, yaw) -> np.ndarray:
    """The voltages (1)-(2) of ``model`` need to follow the references exactly [V], shape (N, 2).

    ``pitch`` and ``yaw`` are (value, rate, acceleration) arrays [rad, rad/s, rad/s^2]."""
    th, thd, thdd = pitch
    _, phd, phdd = yaw
    g = model.get("g", 9.81)
    s, c = np.sin(th), np.cos(th)
    mal2 = model["Ma"] * model["la"] ** 2
    tp = (model["Jp"] + mal2) * thdd + model["Ma"] * g * model["la"] * c + model["Dp"] * thd + mal2 * phd ** 2 * s * c
    ty = (model["Jy"] + mal2 * c * c) * phdd + model["Dy"] * phd - 2 * mal2 * phd * thd * s * c
    k = np.array([[model["Kpp"], model["Kpy"]], [model["Kyp"], model["Kyy"]]])
    return np.linalg.solve(k, np.stack([tp, ty]).reshape(2, -1)).T


def _pitch_span(duration: float, pitch_offset: float, pitch_span: Optional[float], budget: float,
                stops: Tuple[float, float]) -> float:
    """The pitch span [rad] of a request, its default filled in.

    Parameters
    ----------
    duration : float
        Length of the experiment [s].
    pitch_offset : float
        Pitch reference's centre [rad].
    pitch_span : float or None
        Requested pitch span [rad]; None for 70 % of the distance to the nearer stop.
    budget : float
        Requested share of S_max.
    stops : (float, float)
        The pitch stops [rad].

    Raises
    ------
    InputError
        Every problem of the request at once.
    """
    lo, hi = stops
    room = min(pitch_offset - lo, hi - pitch_offset)
    problems = []
    if duration < 20:
        problems.append(f"--duration {duration:g}: at least 20 s (60 s or more gives tight intervals)")
    if room <= 0:
        problems.append(f"--pitch-offset {pitch_offset:g}: outside the pitch stops [{lo:g}, {hi:g}] rad")
    if pitch_span is None:
        pitch_span = 0.7 * max(room, 0.0)
    elif pitch_span > room:
        problems.append(f"--pitch-span {pitch_span:g}: more than the {room:.3g} rad to the nearer stop")
    if not 0 < budget <= 1:
        problems.append(f"--budget {budget:g}: a share of S_max in (0, 1]")
    if problems:
        raise InputError(problems)
    return pitch_span


def _check_hold(nominal: Mapping[str, float], pitch_offset: float, budget: float, s_max: float) -> None:
    """Refuse an offset [rad] whose mere holding needs more than ``budget`` x ``s_max`` [V] on the nominal
    model: no scale of the references could then keep the budget."""
    hold = reference_voltages(nominal, (np.full(1, pitch_offset), np.zeros(1), np.zeros(1)),
                              (np.zeros(1), np.zeros(1), np.zeros(1)))
    if np.abs(hold).max() > budget * s_max:
        raise InputError([f"the nominal model needs {np.abs(hold).max():.3g} V only to hold the pitch at "
                          f"{pitch_offset:g} rad, more than the budget {budget:g} x S_max = {budget * s_max:g} V: "
                          f"choose another --pitch-offset or a larger --budget"])


def _peak_voltage(nominal: Mapping[str, float], pitch_terms, yaw_terms, t: np.ndarray, pitch_offset: float,
                  scale: float) -> float:
    """The largest voltage [V] the nominal model needs to follow the multisines, amplitudes times ``scale``,
    at the times ``t`` [s]."""
    pt = [{**x, "amplitude": x["amplitude"] * scale} for x in pitch_terms]
    yt = [{**x, "amplitude": x["amplitude"] * scale} for x in yaw_terms]
    v = reference_voltages(nominal, _multisine(pt, t, pitch_offset), _multisine(yt, t))
    return float(np.abs(v).max())


def _budget_scale(nominal: Mapping[str, float], pitch_terms, yaw_terms, t: np.ndarray, pitch_offset: float,
                  budget: float, s_max: float) -> float:
    """The scale of the multisines' amplitudes that keeps the nominal voltages within ``budget`` x ``s_max``
    [V]: 1 when they already are, else the largest found by bisection (the peak grows with the scale)."""
    if not _peak_voltage(nominal, pitch_terms, yaw_terms, t, pitch_offset, 1.0) > budget * s_max:
        return 1.0  # "not above" rather than "within": a NaN peak keeps the scale 1, as it always did
    a, b = 0.0, 1.0
    for _ in range(30):
        m = 0.5 * (a + b)
        within = _peak_voltage(nominal, pitch_terms, yaw_terms, t, pitch_offset, m) <= budget * s_max
        a, b = (m, b) if within else (a, m)
    return a


def _scenario_data(name: str, duration: float, seed: int, pitch_offset: float, pitch_terms, yaw_terms,
                   plant: Dict[str, Any], controller: Dict[str, Any]) -> Dict[str, Any]:
    """The experiment's scenario data: 1 kHz steps and log over ``duration`` [s], the multisine references
    (offset [rad]), and the rig's plant and controller tables when it has them."""
    data: Dict[str, Any] = {
        "name": name,
        "description": f"identification experiment: multisine references on both axes ({duration:g} s, seed "
                       f"{seed}), the current design in closed loop, logged at 1 kHz",
        "simulation": {"start_time": 0.0, "stop_time": float(duration), "step_size": 0.001,
                       "output_interval": 0.001, "settle_time": min(10.0, duration / 2)},
        "reference": {"pitch": {"kind": "sine", "offset": float(pitch_offset), "terms": pitch_terms},
                      "yaw": {"kind": "sine", "terms": yaw_terms}},
    }
    if plant:
        data["plant"] = plant
    if controller:
        data["controller"] = controller
    return data


def _note(pitch_offset: float, pitch_span: float, yaw_span: float, scale: float, budget: float,
          s_max: float) -> str:
    """The header note of an experiment file: what it is (spans [rad], budget [V]) and how to use it."""
    return (f"An identification experiment (heli-cosim excite): the current design in closed loop on multisine\n"
            f"references, pitch {pitch_offset:g} +- {pitch_span * scale:.3g} rad, yaw +- {yaw_span * scale:.3g} rad "
            f"(scaled by {scale:.3g} so that the\n"
            f"nominal model needs at most {budget:g} x S_max = {budget * s_max:g} V); the small fast terms are the "
            f"dither. Logged at 1 kHz.\n"
            f"On the simulated rig: heli-cosim run THIS_FILE --out RUN, then heli-cosim identify RUN ...\n"
            f"On a real rig: play the references (heli-cosim excite --signals) in the real-time host with the\n"
            f"same design, log time, the applied voltages and the encoder angles; see docs/identification.md.")


def experiment(rig: Optional[Mapping[str, Any]], nominal: Mapping[str, float], *, duration: float = 60.0,
               seed: int = 1, budget: float = 0.75, pitch_span: Optional[float] = None, yaw_span: float = 0.8,
               pitch_offset: float = 0.0, name: str = "identification_experiment") -> Tuple[Dict[str, Any], str]:
    """The scenario of an identification experiment.

    Parameters
    ----------
    rig : mapping or None
        A rig scenario's parsed TOML (its ``[plant]`` and ``[controller]`` are kept: on the simulated rig the
        plant stands in for the real one, and the controller is the current design), or None for the FMUs'
        defaults.
    nominal : mapping
        The controller's nominal model (``Jp`` ... ``Kyy``, SI), for the voltage budget.
    duration : float
        Length of the experiment [s].
    seed : int
        Seed of the multisines' phases.
    budget : float
        Largest share of S_max the references may need through the nominal model.
    pitch_span, yaw_span : float
        Largest excursion of the pitch and yaw references from their offsets [rad]; the pitch span defaults to
        70 % of the distance to the nearer stop.
    pitch_offset : float
        Pitch reference's centre [rad].
    name : str
        The scenario's name.

    Returns
    -------
    (dict, str)
        The scenario's data and a note of what it is (for the file's header).

    Raises
    ------
    InputError
        When the nominal model cannot hold the offset within the budget, or the spans do not fit the stops.
    """
    plant = dict((rig or {}).get("plant", {}) or {})
    controller = dict((rig or {}).get("controller", {}) or {})
    s_max = float(controller.get("S_max", DEFAULT_S_MAX))
    stops = float(plant.get("pitch_min", -0.65)), float(plant.get("pitch_max", 0.65))
    pitch_span = _pitch_span(duration, pitch_offset, pitch_span, budget, stops)
    rng = np.random.default_rng(seed)
    pitch_terms, yaw_terms = _terms(PITCH_OMEGAS, pitch_span, rng), _terms(YAW_OMEGAS, yaw_span, rng)
    t = np.arange(0.0, duration, 0.01)
    _check_hold(nominal, pitch_offset, budget, s_max)
    scale = _budget_scale(nominal, pitch_terms, yaw_terms, t, pitch_offset, budget, s_max)
    for terms in (pitch_terms, yaw_terms):
        for x in terms:
            x["amplitude"] *= scale
    data = _scenario_data(name, duration, seed, pitch_offset, pitch_terms, yaw_terms, plant, controller)
    return data, _note(pitch_offset, pitch_span, yaw_span, scale, budget, s_max)


def nominal_of(rig: Optional[Mapping[str, Any]], table1: Mapping[str, float]) -> Dict[str, float]:
    """The controller's nominal model of a rig scenario: its ``*_nom`` values, Table 1 for the rest."""
    controller = dict((rig or {}).get("controller", {}) or {})
    model = {n: float(controller.get(f"{n}_nom", table1[n])) for n in PHYSICAL_PARAMETERS}
    model["g"] = float(controller.get("g_nom", table1.get("g", 9.81)))
    return model


def signal_table(data: Mapping[str, Any], step: float = 0.001) -> np.ndarray:
    """The experiment's references as rows (time, theta_ref, phi_ref, their rates and accelerations)."""
    sim = data["simulation"]
    t = np.arange(0.0, sim["stop_time"] + step / 2, step)
    p = _multisine(data["reference"]["pitch"]["terms"], t, data["reference"]["pitch"].get("offset", 0.0))
    y = _multisine(data["reference"]["yaw"]["terms"], t)
    return np.column_stack([t, p[0], y[0], p[1], y[1], p[2], y[2]])
