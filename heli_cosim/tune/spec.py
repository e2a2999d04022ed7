"""Tuning files: what a trial is scored on, what it may change, how it is
scored, and the budget (documented key by key in
``scenarios/tuning/README.md``).  Validation reports every problem with its
key path; nothing runs here."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..errors import InputError
from ..names import CONTROLLER_FMUS, DEFAULT_CONTROLLER
from ..scenario import parse_scenario, resolve_scenario_path
from ..validation import Problems, open_input, read_toml

__all__ = ["TuneSpec", "Parameter", "load_tune", "check_against_fmus", "plant_overrides", "SAMPLERS",
           "PLANT_PARAMETERS"]

SAMPLERS = ("tpe", "cmaes")
PLANT_PARAMETERS = ("Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy")
_TOP_KEYS = {"name", "description", "controller_fmu", "scenarios", "stop_time", "settle_time", "plants",
             "parameters", "objective", "budget"}
MAX_TRIALS = 100_000


@dataclass(frozen=True)
class Parameter:
    """One tuned quantity: a float (linear or log scale), an integer, or a
    choice, written to every controller key in ``keys``."""

    name: str
    keys: Tuple[str, ...]
    kind: str  # "float", "int" or "choice"
    low: Optional[float] = None
    high: Optional[float] = None
    log: bool = False
    choices: Tuple[Any, ...] = ()


@dataclass
class TuneSpec:
    name: str
    source: Path
    controller_fmu: str
    scenarios: List[Tuple[str, Dict[str, Any], Path]]  # (label, parsed TOML, folder)
    plants: List[Dict[str, float]]  # each sample's factors on the nominal plant parameters; {} is the nominal plant
    parameters: List[Parameter]
    effort_weight: float  # [deg / V] on the largest RMS applied voltage
    failed_score: float  # [deg] the score of a trial with a run that did not finish
    trials: int
    sampler: str
    seed: int
    description: str = ""
    stop_time: Optional[float] = None
    settle_time: Optional[float] = None
    runs_per_trial: int = field(init=False)

    def __post_init__(self):
        self.runs_per_trial = len(self.scenarios) * len(self.plants)


def _scenarios(p: Problems, data, folder: Path, stop_time, settle_time):
    raw = data.get("scenarios")
    if not isinstance(raw, list) or not raw or not all(isinstance(x, str) and x for x in raw):
        p.add("scenarios", "must be a non-empty array of scenario file names (relative to the tuning file)")
        return []
    out = []
    for i, name in enumerate(raw):
        path = folder / name
        try:
            scenario = read_toml(path, "scenario")
        except InputError as exc:
            p.add(f"scenarios[{i}]", exc.problems[0].split(": ", 1)[-1] + f" ({path})")
            continue
        data_i = dict(scenario)
        sim = dict(data_i.get("simulation", {}))
        if stop_time is not None:
            sim["stop_time"] = stop_time
        if settle_time is not None:
            sim["settle_time"] = settle_time
        data_i["simulation"] = sim
        try:
            parse_scenario(data_i, f"{path} (as tuned)", path.parent, path.stem)
        except InputError as exc:
            p.extend(exc.problems)
            continue
        out.append((path.stem, data_i, path.parent))
    return out


def _plants(p: Problems, data) -> List[Dict[str, float]]:
    """The nominal plant, then ``samples`` plants with each listed parameter
    drawn uniformly within +-spread of the FMU's value (applied as a factor)."""
    t = p.table(data, "plants", "", default={}) or {}
    p.unknown_keys(t, ("samples", "seed", "spread", "parameters"), "plants")
    samples = p.integer(t, "samples", "plants", default=0, minimum=0, maximum=1000)
    seed = p.integer(t, "seed", "plants", default=0, minimum=0, maximum=2 ** 63 - 1)
    spread = p.number(t, "spread", "plants", default=0.2, positive=True)
    if spread is not None and spread >= 1.0:
        p.add("plants.spread", f"must be below 1 (a relative half-width), got {spread!r}")
        spread = None
    names = t.get("parameters", list(PLANT_PARAMETERS))
    if not isinstance(names, list) or not names or any(n not in PLANT_PARAMETERS for n in names):
        p.add("plants.parameters", f"must be a non-empty array of plant parameters from {', '.join(PLANT_PARAMETERS)}")
        names = []
    if samples is None or seed is None or spread is None or not names:
        return [{}]
    rng = np.random.default_rng(seed)
    factors = rng.uniform(1 - spread, 1 + spread, (samples, len(names)))
    # factors of the nominal values, which the plant FMU declares (see plant_overrides)
    return [{}] + [{n: float(f) for n, f in zip(names, row)} for row in factors]


def _parameter(p: Problems, name: str, spec: Any) -> Optional[Parameter]:
    loc = f"parameters.{name}"
    if not isinstance(spec, dict):
        p.add(loc, "must be a table: {low, high, log?, integer?, keys?} or {choices, keys?}")
        return None
    p.unknown_keys(spec, ("low", "high", "log", "integer", "choices", "keys"), loc)
    keys = spec.get("keys", [name])
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) and k for k in keys):
        p.add(f"{loc}.keys", "must be a non-empty array of controller parameter names")
        return None
    if "choices" in spec:
        choices = spec["choices"]
        if not isinstance(choices, list) or len(choices) < 2 or not all(isinstance(c, (bool, int, float, str)) for c in choices):
            p.add(f"{loc}.choices", "must be an array of at least two values")
            return None
        return Parameter(name, tuple(keys), "choice", choices=tuple(choices))
    n_before = len(p)
    low = p.number(spec, "low", loc, required=True)
    high = p.number(spec, "high", loc, required=True)
    log = p.boolean(spec, "log", loc, default=False)
    integer = p.boolean(spec, "integer", loc, default=False)
    if len(p) > n_before:
        return None
    if not low < high:
        p.add(loc, f"low ({low!r}) must be below high ({high!r})")
        return None
    if log and low <= 0:
        p.add(f"{loc}.low", f"must be > 0 on a log scale, got {low!r}")
        return None
    if integer and (low != int(low) or high != int(high)):
        p.add(loc, "low and high of an integer parameter must be whole numbers")
        return None
    return Parameter(name, tuple(keys), "int" if integer else "float", low, high, bool(log))


def load_tune(path) -> TuneSpec:
    """Read and validate a tuning file; one :class:`~heli_cosim.errors.InputError`
    lists every problem."""
    path = resolve_scenario_path(path, "tuning")
    data, p, name = open_input(path, "tuning", _TOP_KEYS)
    controller = p.choice(data, "controller_fmu", "", CONTROLLER_FMUS, default=DEFAULT_CONTROLLER)
    stop_time = p.number(data, "stop_time", "", positive=True)
    settle_time = p.number(data, "settle_time", "", nonnegative=True)
    scenarios = _scenarios(p, data, path.parent, stop_time, settle_time)
    plants = _plants(p, data)
    params_table = p.table(data, "parameters", "", default=None) or {}
    if not params_table:
        p.add("parameters", "missing (required: at least one tuned parameter)")
    parameters = [x for x in (_parameter(p, k, v) for k, v in params_table.items()) if x is not None]
    keys = [k for x in parameters for k in x.keys]
    if len(keys) != len(set(keys)):
        p.add("parameters", "a controller key is set by more than one tuned parameter")
    objective = p.table(data, "objective", "", default={}) or {}
    p.unknown_keys(objective, ("effort_weight", "failed_score"), "objective")
    effort = p.number(objective, "effort_weight", "objective", default=0.0, nonnegative=True)
    failed = p.number(objective, "failed_score", "objective", default=1000.0, positive=True)
    budget = p.table(data, "budget", "", default={}) or {}
    p.unknown_keys(budget, ("trials", "sampler", "seed"), "budget")
    trials = p.integer(budget, "trials", "budget", default=100, minimum=1, maximum=MAX_TRIALS)
    sampler = p.choice(budget, "sampler", "budget", SAMPLERS, default="tpe")
    seed = p.integer(budget, "seed", "budget", default=0, minimum=0, maximum=2 ** 32 - 1)
    p.raise_if_any()
    return TuneSpec(name=name, source=path, controller_fmu=controller, scenarios=scenarios, plants=plants,
                    parameters=parameters, effort_weight=effort, failed_score=failed, trials=trials,
                    sampler=sampler, seed=seed, description=str(data.get("description", "")),
                    stop_time=stop_time, settle_time=settle_time)


def plant_overrides(spec: TuneSpec, plant_file) -> List[Dict[str, float]]:
    """The ``[plant]`` values of each plant sample: factor x the FMU's declared value."""
    return [{k: float(plant_file.variables[k].start) * f for k, f in factors.items()} for factors in spec.plants]


def check_against_fmus(spec: TuneSpec, files) -> None:
    """Every tuned key is a parameter of the controller FMU, every range within
    its declared bounds (``files``: {"plant": FmuFile, "controller": FmuFile})."""
    from ..validation import check_value
    p = Problems(str(spec.source))
    ctrl = files["controller"]
    params = {n: ctrl.variables[n] for n in ctrl.names("parameter")}
    for x in spec.parameters:
        for key in x.keys:
            if key not in params:
                p.add(f"parameters.{x.name}", f"{ctrl.model_identifier} has no parameter {key!r}")
                continue
            values = x.choices if x.kind == "choice" else (
                (int(x.low), int(x.high)) if x.kind == "int" else (x.low, x.high))
            for v in values:
                message = check_value(params[key], v)
                if message:
                    p.add(f"parameters.{x.name}", f"{key}: {message}")
    p.raise_if_any()
