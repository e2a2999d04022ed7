"""Tuning files: what a trial is scored on, what it may change, how it is
scored, and the budget (documented key by key in
``scenarios/tuning/README.md``).  Validation reports every problem with its
key path; nothing runs here."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from ..errors import InputError
from ..names import CONTROLLER_FMUS, DEFAULT_CONTROLLER, DEFAULT_FMI_VERSION, PHYSICAL_PARAMETERS, twin_of
from ..plants import PlantSpec, parse_plants
from ..scenario import derive, fmi_version_of, resolve_scenario_path, with_fmi_version
from ..validation import Problems, check_value, open_input, read_toml, typed_value

__all__ = ["TuneSpec", "Parameter", "Objective", "load_tune", "check_against_fmus", "plant_overrides", "SAMPLERS",
           "PRUNERS", "PLANT_PARAMETERS"]

SAMPLERS = ("tpe", "cmaes")
PRUNERS = ("median", "hopeless", "none")
PLANT_PARAMETERS = PHYSICAL_PARAMETERS
_TOP_KEYS = {"name", "description", "controller_fmu", "scenarios", "fixed_scenarios", "stop_time", "settle_time",
             "plants", "parameters", "objective", "budget"}
MAX_TRIALS = 100_000
BEST_SUFFIX = "_best"  # best.toml's scenario is named "<tuning name>_best"


@dataclass(frozen=True)
class Parameter:
    """One tuned quantity: a float (linear or log scale), an integer, or a
    choice, written to every controller key in ``keys``."""

    name: str
    keys: Tuple[str, ...]
    kind: str  # "float", "int", "choice" or "fixed" (its one value in ``choices``)
    low: Optional[float] = None
    high: Optional[float] = None
    log: bool = False
    choices: Tuple[Any, ...] = ()


@dataclass(frozen=True)
class Objective:
    """How a trial is scored, from its figures at their worst over every run
    and axis (scenarios/tuning/README.md):

    * ``form = "weighted"``: the worst steady RMS tracking error [deg] plus a
      weight times each penalty (effort, saturation, chatter, peak |u| beyond
      S_max);
    * ``form = "targets"``: the worst ratio of a figure to its target, max(E/E0,
      S/S0, C/C0, U/U0), plus ``error_tiebreak`` x E/E0: below 1 every target
      is met, and among such designs the smaller error wins.
    """

    form: str = "weighted"  # or "targets"
    effort_weight: float = 0.0  # [deg/V] x the largest RMS applied voltage
    saturation_weight: float = 0.0  # [deg] x the largest saturated fraction (0..1) of the steady samples
    chatter_weight: float = 0.0  # [deg/V] x the largest chatter (metrics: RMS sample-to-sample change of sat(u))
    peak_weight: float = 0.0  # [deg/V] x the largest excess of peak |u| over S_max
    rms_target_deg: float = 0.2  # [deg] E0
    saturated_target: float = 0.02  # [-] S0, a share of the steady samples
    chatter_target_v: float = 10.0  # [V] C0
    peak_target_v: float = 60.0  # [V] U0, of |u| before saturation
    error_tiebreak: float = 0.1  # [-]
    failed_score: float = 1000.0  # a trial with a run that diverged or failed

    def score(self, worst: Dict[str, float]) -> float:
        """The score of a trial's worst figures (keys as :data:`WORST_KEYS`;
        ``rms_ratio`` is the worst RMS error over its run's target, which is
        ``rms_target_deg`` unless a fixed scenario sets its own)."""
        if self.form == "targets":
            e = worst["rms_ratio"]
            return max(e, worst["saturated"] / self.saturated_target, worst["chatter_v"] / self.chatter_target_v,
                       worst["peak_v"] / self.peak_target_v) + self.error_tiebreak * e
        return (worst["rms_deg"] + self.effort_weight * worst["effort_v"]
                + self.saturation_weight * worst["saturated"] + self.chatter_weight * worst["chatter_v"]
                + self.peak_weight * worst["peak_excess_v"])


WORST_KEYS = ("rms_deg", "rms_ratio", "effort_v", "saturated", "chatter_v", "peak_v", "peak_excess_v")
OBJECTIVE_FORMS = ("weighted", "targets")
STARTS = ("none", "scenario")  # budget.start: where the study's first trial is


@dataclass
class TuneSpec:
    name: str
    source: Path
    controller_fmu: str
    scenarios: List[Tuple[str, Dict[str, Any], Path]]  # (label, scenario data as tuned, folder): on every plant
    plant_spec: PlantSpec
    parameters: List[Parameter]
    objective: Objective
    trials: int
    sampler: str
    seed: int
    pruner: str = "hopeless"
    start: str = "none"  # "scenario": the first trial is the design the scenarios hold (see first_design)
    description: str = ""
    stop_time: Optional[float] = None
    settle_time: Optional[float] = None
    # (label, data, folder, its own RMS target [deg] or None): run once per trial on their own plant
    fixed: List[Tuple[str, Dict[str, Any], Path, Optional[float]]] = field(default_factory=list)
    # With start = "scenario": {tuned parameter: its value in the first scenario, else the FMU's default},
    # set by check_against_fmus; the study's first trial.
    first_design: Optional[Dict[str, Any]] = None

    @property
    def runs_per_trial(self) -> int:
        return len(self.fixed) + len(self.scenarios) * self.plant_spec.count

    @property
    def effort_weight(self) -> float:
        return self.objective.effort_weight

    @property
    def failed_score(self) -> float:
        return self.objective.failed_score

    def _every_scenario(self) -> List[Tuple[str, Dict[str, Any]]]:
        """(label, data) of every scenario a trial runs: the fixed ones, then those on every plant."""
        return [(label, d) for label, d, *_ in self.fixed] + [(label, d) for label, d, _ in self.scenarios]

    @property
    def fmi_version(self) -> int:
        """The FMI version the study runs on: the one its scenarios (fixed ones
        included) state, 2 when none does (:meth:`run_on` makes them agree)."""
        versions = sorted({fmi_version_of(d) for _, d in self._every_scenario()})
        return versions[0] if versions else DEFAULT_FMI_VERSION

    def run_with(self, implementation: Optional[str]) -> None:
        """Tune the controller's ``implementation`` twin ("python" or "c", ``--impl``;
        None: the file's ``controller_fmu``).  The twins have one interface, so the
        parameters and ranges are the same; the fingerprint names the FMU, so a
        study of each twin has its own folder."""
        if implementation is not None:
            self.controller_fmu = twin_of(self.controller_fmu, implementation)

    def run_on(self, fmi_version: Optional[int]) -> None:
        """Run the study on FMI ``fmi_version`` (``--fmi``): every scenario,
        fixed ones included, is changed where it says otherwise (and with it
        the fingerprint: a study of each version has its own folder).  None
        keeps the scenarios' own version, which must be one: scenarios
        stating different versions are an :class:`~heli_cosim.errors.InputError`."""
        if fmi_version is not None:
            v = int(fmi_version)
            self.scenarios = [(label, with_fmi_version(d, v), folder) for label, d, folder in self.scenarios]
            self.fixed = [(label, with_fmi_version(d, v), folder, target) for label, d, folder, target in self.fixed]
            return
        versions = [(label, fmi_version_of(d)) for label, d in self._every_scenario()]
        if len({v for _, v in versions}) > 1:
            listed = ", ".join(f"{label}: FMI {v}.0" for label, v in versions)
            raise InputError([f"{self.source}: scenarios: run on different FMI versions ({listed}; "
                              "simulation.fmi_version): a tune runs one; give --fmi or make them agree"])

    @property
    def fingerprint(self) -> str:
        """A hash of what makes the study (everything but the trial budget):
        the identity of the folder and journal it lives in."""
        import hashlib
        import json
        text = json.dumps({"controller_fmu": self.controller_fmu, "scenarios": [d for _, d, _ in self.scenarios],
                           "fixed": [(d, t) for _, d, _, t in self.fixed],
                           "plants": self.plant_spec.identity(), "parameters": [x.__dict__ for x in self.parameters],
                           "objective": self.objective.__dict__, "sampler": self.sampler, "seed": self.seed,
                           "pruner": self.pruner, **self._start_part}, sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


    @property
    def parts(self) -> Dict[str, Any]:
        """What makes the study, part by part (hashes of the large parts), so
        that a refused resume can say which part changed."""
        import hashlib
        import json

        def digest(value) -> str:
            text = json.dumps(value, sort_keys=True, default=list)
            return hashlib.sha256(text.encode()).hexdigest()[:12]
        return {"controller_fmu": self.controller_fmu,
                "scenarios": digest([d for _, d, _ in self.scenarios]),
                "fixed_scenarios": digest([(d, t) for _, d, _, t in self.fixed]),
                "plants": digest(self.plant_spec.identity()),
                "parameter ranges": digest([x.__dict__ for x in self.parameters]),
                "objective": digest(self.objective.__dict__),
                "sampler": self.sampler, "seed": self.seed, "pruner": self.pruner, **self._start_part}

    @property
    def _start_part(self) -> Dict[str, str]:
        """The start among what makes the study, when it is not the default (a
        study from before the key keeps its fingerprint)."""
        return {} if self.start == "none" else {"start": self.start}

    def input_files(self) -> List[Path]:
        """The files the study reads: the tuning file and its scenario files."""
        return [self.source] + [Path(folder) / f"{label}.toml"
                                for label, _, folder, *_ in [*self.scenarios, *self.fixed]]

    def distributions(self) -> Dict[str, Dict[str, Any]]:
        """The Optuna distribution of each tuned parameter, as Optuna writes it
        to a journal (``{"name": ..., "attributes": ...}``)."""
        import json
        from optuna.distributions import (CategoricalDistribution, FloatDistribution, IntDistribution,
                                          distribution_to_json)
        out = {}
        for x in self.parameters:
            if x.kind == "float":
                d = FloatDistribution(x.low, x.high, log=x.log)
            elif x.kind == "int":
                d = IntDistribution(int(x.low), int(x.high), log=x.log)
            elif x.kind == "choice":
                d = CategoricalDistribution(list(x.choices))
            else:
                continue
            out[x.name] = json.loads(distribution_to_json(d))
        return out


def _read_scenario(p: Problems, where: str, path: Path, overlay: Dict[str, float]):
    """(label, data as tuned, folder) of one scenario file, or None (problems recorded)."""
    try:
        scenario = read_toml(path, "scenario")
    except InputError as exc:
        p.add(where, exc.problems[0].split(": ", 1)[-1] + f" ({path})")
        return None
    try:
        tuned = derive(scenario, simulation=overlay, where=f"{path} (as tuned)", base_dir=path.parent,
                       default_name=path.stem)
    except InputError as exc:
        p.extend(exc.problems)
        return None
    return path.stem, tuned.data, path.parent


def _scenarios(p: Problems, data, folder: Path, stop_time, settle_time):
    raw = data.get("scenarios")
    if not isinstance(raw, list) or not raw or not all(isinstance(x, str) and x for x in raw):
        p.add("scenarios", "must be a non-empty array of scenario file names (relative to the tuning file)")
        return []
    overlay = {k: v for k, v in (("stop_time", stop_time), ("settle_time", settle_time)) if v is not None}
    out = [x for x in (_read_scenario(p, f"scenarios[{i}]", folder / name, overlay) for i, name in enumerate(raw))
           if x is not None]
    plants = [d.get("plant", {}) for _, d, _ in out]
    for i, plant in enumerate(plants[1:], start=1):
        differs = [n for n in PHYSICAL_PARAMETERS if plant.get(n) != plants[0].get(n)]
        if differs:
            p.add(f"scenarios[{i}]", f"sets plant {', '.join(differs)} differently from scenarios[0]: the plant "
                                     "samples of a tuning are drawn around one nominal plant")
    return out


def _fixed_scenarios(p: Problems, data, folder: Path, stop_time, settle_time):
    """``fixed_scenarios = [{ file = "...", rms_target_deg = 0.1 }, ...]``: run once per trial, on
    their own plant (no plant samples), each with its own RMS target if it sets one."""
    raw = data.get("fixed_scenarios", [])
    if not isinstance(raw, list):
        p.add("fixed_scenarios", "must be an array of { file = NAME, rms_target_deg = X } tables")
        return []
    overlay = {k: v for k, v in (("stop_time", stop_time), ("settle_time", settle_time)) if v is not None}
    out = []
    for i, entry in enumerate(raw):
        where = f"fixed_scenarios[{i}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str) or not entry["file"]:
            p.add(where, "must be a table { file = NAME, rms_target_deg = X (optional) }")
            continue
        p.unknown_keys(entry, ("file", "rms_target_deg"), where)
        target = p.number(entry, "rms_target_deg", where, positive=True)
        read = _read_scenario(p, where, folder / entry["file"], overlay)
        if read is not None:
            out.append((*read, target))
    return out


def _parameter(p: Problems, name: str, spec: Any) -> Optional[Parameter]:
    loc = f"parameters.{name}"
    if not isinstance(spec, dict):
        p.add(loc, "must be a table: {low, high, log?, integer?, keys?} or {choices, keys?}")
        return None
    p.unknown_keys(spec, ("low", "high", "log", "integer", "choices", "keys", "value"), loc)
    keys = spec.get("keys", [name])
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) and k for k in keys):
        p.add(f"{loc}.keys", "must be a non-empty array of controller parameter names")
        return None
    if "value" in spec:  # held fixed in every trial (e.g. the LQR's r, of which only the ratio Q/r matters)
        value = spec["value"]
        if set(spec) - {"value", "keys"} or not isinstance(value, (bool, int, float, str)):
            p.add(loc, "a fixed parameter is { value = V, keys = [...] } with a single value")
            return None
        return Parameter(name, tuple(keys), "fixed", choices=(value,))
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
    if name is not None:  # the best design is written as the scenario "<name>_best": it must be a name too
        name = p.name(name, suffix=BEST_SUFFIX)
    controller = p.choice(data, "controller_fmu", "", CONTROLLER_FMUS, default=DEFAULT_CONTROLLER)
    stop_time = p.number(data, "stop_time", "", positive=True)
    settle_time = p.number(data, "settle_time", "", nonnegative=True)
    scenarios = _scenarios(p, data, path.parent, stop_time, settle_time)
    fixed = _fixed_scenarios(p, data, path.parent, stop_time, settle_time)
    plant_spec = parse_plants(p, data) or PlantSpec()
    params_table = p.table(data, "parameters", "", default=None) or {}
    if not params_table:
        p.add("parameters", "missing (required: at least one tuned parameter)")
    parameters = [x for x in (_parameter(p, k, v) for k, v in params_table.items()) if x is not None]
    keys = [k for x in parameters for k in x.keys]
    if len(keys) != len(set(keys)):
        p.add("parameters", "a controller key is set by more than one tuned parameter")
    objective = _objective(p, data)
    if objective.form != "targets" and any(t is not None for *_, t in fixed):
        p.add("fixed_scenarios", "an rms_target_deg of its own needs objective.form = \"targets\"")
    budget = p.table(data, "budget", "", default={}) or {}
    p.unknown_keys(budget, ("trials", "sampler", "seed", "pruner", "start"), "budget")
    trials = p.integer(budget, "trials", "budget", default=100, minimum=1, maximum=MAX_TRIALS)
    sampler = p.choice(budget, "sampler", "budget", SAMPLERS, default="tpe")
    seed = p.integer(budget, "seed", "budget", default=0, minimum=0, maximum=2 ** 32 - 1)
    pruner = p.choice(budget, "pruner", "budget", PRUNERS, default="hopeless")
    start = p.choice(budget, "start", "budget", STARTS, default="none")
    p.raise_if_any()
    return TuneSpec(name=name, source=path, controller_fmu=controller, scenarios=scenarios, plant_spec=plant_spec,
                    parameters=parameters, objective=objective, trials=trials, sampler=sampler, seed=seed,
                    pruner=pruner, start=start, description=str(data.get("description", "")), stop_time=stop_time,
                    settle_time=settle_time, fixed=fixed)


def _objective(p: Problems, data) -> Objective:
    t = p.table(data, "objective", "", default={}) or {}
    weights = ("effort_weight", "saturation_weight", "chatter_weight", "peak_weight", "error_tiebreak")
    targets = ("rms_target_deg", "saturated_target", "chatter_target_v", "peak_target_v")
    p.unknown_keys(t, ("form", "failed_score") + weights + targets, "objective")
    defaults = Objective()
    form = p.choice(t, "form", "objective", OBJECTIVE_FORMS, default="weighted")
    values = {k: p.number(t, k, "objective", default=getattr(defaults, k), nonnegative=True) for k in weights}
    values.update({k: p.number(t, k, "objective", default=getattr(defaults, k), positive=True) for k in targets})
    failed = p.number(t, "failed_score", "objective", default=1000.0, positive=True)
    if form is None or failed is None or any(v is None for v in values.values()):
        return defaults
    given = set(t)
    other = {"weighted": targets + ("error_tiebreak",), "targets": weights[:4]}[form]
    for k in sorted(given & set(other)):
        p.add(f"objective.{k}", f"has no effect with form = {form!r}")
    return Objective(form=form, failed_score=failed, **values)


def nominal_plant(spec: TuneSpec, plant_file) -> Dict[str, float]:
    """The nominal value of each spread parameter: the scenarios' ``[plant]``
    value, else the plant FMU's declared start value."""
    base = spec.scenarios[0][1].get("plant", {}) if spec.scenarios else {}
    return {n: float(base.get(n, plant_file.variables[n].start)) for n in spec.plant_spec.parameters}


def plant_overrides(spec: TuneSpec, plant_file) -> List[Dict[str, Any]]:
    """The ``[plant]`` overlay of each plant sample (``{}``: the scenarios' own plant)."""
    integers = tuple(n for n, v in plant_file.variables.items() if v.type == "Integer")
    return spec.plant_spec.draw(nominal_plant(spec, plant_file), integers)


def check_against_fmus(spec: TuneSpec, files) -> None:
    """Every tuned key is a parameter of the controller FMU, every range within
    its declared bounds, every plant sample's value within the plant FMU's
    (``files``: {"plant": FmuFile, "controller": FmuFile})."""
    p = Problems(str(spec.source))
    ctrl = files["controller"]
    params = {n: ctrl.variables[n] for n in ctrl.names("parameter")}
    for x in spec.parameters:
        for key in x.keys:
            if key not in params:
                p.add(f"parameters.{x.name}", f"{ctrl.model_identifier} has no parameter {key!r}")
                continue
            values = x.choices if x.kind in ("choice", "fixed") else (
                (int(x.low), int(x.high)) if x.kind == "int" else (x.low, x.high))
            for v in values:
                message = check_value(params[key], v)
                if message:
                    p.add(f"parameters.{x.name}", f"{key}: {message}")
    spec.plant_spec.check(p, files["plant"])
    if spec.start == "scenario":
        spec.first_design = _first_design(p, spec, params)
    p.raise_if_any()


def _first_design(p: Problems, spec: TuneSpec, params) -> Dict[str, Any]:
    """The design the first scenario holds, as the tuned parameters' values:
    each key's value in its ``[controller]``, else the FMU's default (``params``:
    the controller FMU's parameters).  A value the key's FMU variable refuses, a
    parameter whose keys hold different values, a value outside the range or
    the choices, or a fixed parameter whose value the scenario does not hold, is
    a problem in ``p`` naming the key and where its value came from."""
    controller = spec.scenarios[0][1].get("controller", {}) if spec.scenarios else {}
    label = f"{spec.scenarios[0][0]}.toml" if spec.scenarios else "the scenario"
    design: Dict[str, Any] = {}
    for x in spec.parameters:
        where = f"budget.start = \"scenario\": parameters.{x.name}"
        if any(k not in params for k in x.keys):
            continue  # named already: the FMU has no such parameter
        given = [(k, controller[k], f"[controller] of {label}") if k in controller
                 else (k, typed_value(params[k], params[k].start), "the FMU's default") for k in x.keys]
        refused = [(k, v, src, check_value(params[k], v)) for k, v, src in given]
        for k, v, src, message in refused:
            if message:
                p.add(where, f"{k} = {v!r} ({src}): {message}")
        if any(message for *_, message in refused):
            continue
        values = [v for _, v, _ in given]
        if any(v != values[0] for v in values[1:]):
            p.add(where, "its keys hold different values, and one first trial cannot start from both: " +
                  ", ".join(f"{k} = {v!r} ({src})" for k, v, src in given))
            continue
        key, value, source = given[0]
        if x.kind == "fixed":
            if value != x.choices[0]:
                p.add(where, f"is fixed at {x.choices[0]!r}, and {key} = {value!r} ({source}): the first trial "
                             "would not be the scenario's design")
            continue
        if x.kind in ("float", "int"):
            if x.kind == "int" and (isinstance(value, bool) or value != int(value)):
                p.add(where, f"{key} = {value!r} ({source}) is not a whole number")
                continue
            value = float(value) if x.kind == "float" else int(value)
            if not x.low <= value <= x.high:
                p.add(where, f"{key} = {value!r} ({source}) lies outside the range [{x.low!r}, {x.high!r}]")
                continue
        elif not any(value == c and isinstance(value, bool) == isinstance(c, bool) for c in x.choices):
            p.add(where, f"{key} = {value!r} ({source}) is not one of the choices {list(x.choices)}")
            continue
        design[x.name] = value
    return design
