"""Sweep files: parsing, validation and expansion into runs.

A sweep file (TOML, documented in ``scenarios/sweeps/README.md``) names a
base scenario, a grid over scenario keys and/or Monte Carlo sampling of
scenario values.  :func:`load_sweep` validates the file (every problem at
once, each with its key path); :func:`expand` turns it into runs, each a
fully resolved scenario keyed by a hash of its content, and validates every
run (against the FMUs when given) before anything runs.  No FMU is stepped
here.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from ..errors import InputError
from ..fmuset import FmuSet
from ..names import CONTROLLER_FMUS, DEFAULT_CONTROLLER, PLANT_FMU, twin_of
from ..plants import PlantSpec, parse_plants
from ..scenario import (check_overrides, derive, fmi_version_of, fmi_version_problem, resolve_scenario_path,
                        with_fmi_version)
from ..validation import Problems, is_number, open_input, read_toml
from .. import keypaths

__all__ = ["SweepSpec", "Distribution", "Run", "load_sweep", "expand", "expand_with_fmus", "scenario_key",
           "DEFAULT_DIVERGENCE_BOUND", "MAX_RUNS"]

_TOP_KEYS = {"name", "description", "base", "divergence_bound", "grid", "monte_carlo", "plants"}
PLANT_SAMPLE = "plant_sample"  # the run table's column of the plant sample (0: the base plant when nominal)
_DISTRIBUTIONS = {"uniform": ({"low", "high"}, set()), "normal": ({"std"}, {"mean"})}
DEFAULT_DIVERGENCE_BOUND = 2 * math.pi  # [rad]: a full turn of pitch is not a flight any more
MAX_RUNS = 100_000  # grid combinations x samples: beyond this a sweep is a typo


@dataclass
class Distribution:
    """How one key path is sampled: ``uniform(a, b)`` or ``normal(mean a, std b)``,
    added to the nominal value, or multiplying it by (1 + x) when ``relative``."""

    path: str
    kind: str  # "uniform" or "normal"
    relative: bool
    a: float  # low (uniform) or mean (normal)
    b: float  # high (uniform) or std (normal)


@dataclass
class SweepSpec:
    """A validated sweep file."""

    name: str
    source: Path
    base: Dict[str, Any]  # the base scenario's parsed TOML
    base_dir: Path
    divergence_bound: float  # [rad]
    grid: Dict[str, List[Any]]
    samples: int
    seed: int
    distributions: List[Distribution]
    description: str = ""
    plants: Optional[PlantSpec] = None  # the [plants] table: plant samples crossed with the grid
    implementation: Optional[str] = None  # "python" or "c": every run's controller as that twin; None: as written
    base_file: Optional[Path] = None  # the base scenario's file (an input: never overwritten)

    @property
    def fingerprint(self) -> str:
        """A hash of what makes the experiment (base, grid, sampling, bound):
        the identity of the folder its results go to."""
        plants = None if self.plants is None else {k: (list(v) if isinstance(v, tuple) else v)
                                                   for k, v in self.plants.identity().items()}
        made = {"base": self.base, "grid": self.grid, "samples": self.samples, "seed": self.seed,
                "distributions": [d.__dict__ for d in self.distributions],
                "divergence_bound": self.divergence_bound, "plants": json.loads(json.dumps(plants))}
        if self.implementation is not None:  # the other twin's runs are another experiment's
            made["implementation"] = self.implementation
        return _key(made)

    def input_files(self) -> List[Path]:
        """The files the sweep reads: the sweep file and its base scenario."""
        return [self.source] + ([self.base_file] if self.base_file is not None else [])

    @property
    def parts(self) -> Dict[str, str]:
        """A hash of each part of the experiment (base, grid, Monte Carlo,
        plants, bound), so that a refused resume can say which part changed."""
        plants = None if self.plants is None else {k: (list(v) if isinstance(v, tuple) else v)
                                                   for k, v in self.plants.identity().items()}
        return {"base scenario": _key(self.base), "grid": _key(self.grid),
                "monte_carlo": _key({"samples": self.samples, "seed": self.seed,
                                     "distributions": [d.__dict__ for d in self.distributions]}),
                "plants": _key(json.loads(json.dumps(plants))), "divergence_bound": _key(self.divergence_bound),
                **({} if self.implementation is None else {"implementation": self.implementation})}

    @property
    def fmi_version(self) -> int:
        """The FMI version every run of the sweep runs on: the base scenario's
        ``simulation.fmi_version`` (2 when it states none)."""
        return fmi_version_of(self.base, str(self.source))

    def run_with(self, implementation: Optional[str]) -> None:
        """Run every run's controller as its ``implementation`` twin ("python": the
        pythonfmu FMU, "c": its C twin; ``--impl``), whatever the base or the
        grid names; None runs them as written."""
        if implementation is not None:
            twin_of(DEFAULT_CONTROLLER, implementation)  # ValueError for another word
        self.implementation = implementation

    def run_on(self, fmi_version: Optional[int]) -> None:
        """Run the sweep on FMI ``fmi_version`` (``--fmi``; None: the base
        scenario's own): the base is changed where it says otherwise, and so
        are the run keys and the fingerprint, so that the results of the two
        versions never share a folder."""
        if fmi_version is not None:
            self.base = with_fmi_version(self.base, int(fmi_version))

    @property
    def value_columns(self) -> List[str]:
        """The columns of a run table's values: grid keys, sampled keys, then the
        plant sample and the plant parameters it sets."""
        plants = [] if self.plants is None else [PLANT_SAMPLE] + [f"plant.{n}" for n in self.plants.sampled]
        return list(self.grid) + [d.path for d in self.distributions] + plants


@dataclass
class Run:
    """One run of a sweep: its resolved scenario and the values that made it."""

    index: int
    key: str  # hash of the resolved scenario
    values: Dict[str, Any]  # the grid and sampled values of this run, by key path
    scenario: Dict[str, Any]  # resolved scenario data (TOML structure)
    base_dir: str
    where: str = ""  # the run in messages: FILE (run N)


# -- loading ----------------------------------------------------------------
def _base(p: Problems, data: Dict[str, Any], folder: Path):
    base = data.get("base")
    if not isinstance(base, str) or not base:
        p.add("base", "missing (required: the base scenario file, relative to the sweep file)"
              if base is None else f"must be a file name, got {base!r}")
        return {}, folder
    base_path = folder / base
    try:
        return read_toml(base_path, "scenario"), base_path.parent
    except InputError as exc:
        text = exc.problems[0].split(": ", 1)[-1]
        p.add("base", f"scenario file {str(base_path)!r} not found" if text.startswith("no such")
              else f"cannot read {str(base_path)!r}: {text}")
        return {}, folder


def _grid(p: Problems, data: Dict[str, Any]) -> Dict[str, List[Any]]:
    grid: Dict[str, List[Any]] = {}
    raw = p.table(data, "grid", "", default={}, what='a table of "key.path" = [values]') or {}
    for key, values in raw.items():
        problem = keypaths.path_problem(key)
        if problem:
            p.add(f'grid."{key}"', problem)
        elif not isinstance(values, list) or not values:
            p.add(f'grid."{key}"', f"must be a non-empty array of values, got {values!r}")
        else:
            grid[key] = values
    return grid


def _distribution(p: Problems, key: str, spec: Any) -> Optional[Distribution]:
    loc = f'monte_carlo.parameters."{key}"'
    if not isinstance(spec, dict):
        p.add(loc, f"must be a table with a 'distribution' key, got {spec!r}")
        return None
    kind = spec.get("distribution")
    if kind not in _DISTRIBUTIONS:
        p.add(f"{loc}.distribution", f"must be uniform or normal, got {kind!r}")
        return None
    required, optional = _DISTRIBUTIONS[kind]
    p.unknown_keys(spec, required | optional | {"distribution", "relative"}, loc)
    n_before = len(p)
    numbers = {k: p.number(spec, k, loc, required=True) for k in required}
    numbers.update({k: p.number(spec, k, loc, default=0.0) for k in optional})
    relative = p.boolean(spec, "relative", loc, default=False)
    if len(p) > n_before:
        return None
    if kind == "uniform":
        if not numbers["low"] < numbers["high"]:
            p.add(loc, f"low ({numbers['low']!r}) must be below high ({numbers['high']!r})")
            return None
        return Distribution(key, kind, relative, numbers["low"], numbers["high"])
    if not numbers["std"] > 0:
        p.add(f"{loc}.std", f"must be > 0, got {numbers['std']!r}")
        return None
    return Distribution(key, kind, relative, numbers["mean"], numbers["std"])


def _monte_carlo(p: Problems, data: Dict[str, Any], grid: Dict[str, List[Any]]):
    mc = p.table(data, "monte_carlo", "")
    if mc is None:
        return 1, 0, []
    p.unknown_keys(mc, ("samples", "seed", "parameters"), "monte_carlo")
    samples = p.integer(mc, "samples", "monte_carlo", default=1, minimum=1, maximum=MAX_RUNS) or 1
    seed = p.integer(mc, "seed", "monte_carlo", default=0, minimum=0, maximum=2 ** 63 - 1) or 0
    params = mc.get("parameters", {})
    if not isinstance(params, dict) or not params:
        p.add("monte_carlo.parameters", "must be a table of \"key.path\" = {distribution, ...} tables")
        params = {}
    dists = []
    for key, spec in params.items():
        problem = keypaths.path_problem(key) or ("is also a grid key" if key in grid else None)
        if problem:
            p.add(f'monte_carlo.parameters."{key}"', problem)
            continue
        d = _distribution(p, key, spec)
        if d is not None:
            dists.append(d)
    return samples, seed, dists


def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file; :class:`~heli_cosim.errors.InputError`
    listing every problem."""
    path = resolve_scenario_path(path, "sweeps")
    data, p, name = open_input(path, "sweep", _TOP_KEYS)
    base, base_dir = _base(p, data, path.parent)
    base_sim = base.get("simulation")
    if isinstance(base_sim, dict) and fmi_version_problem(base_sim.get("fmi_version", 2)):
        p.add("base", f"{path.parent / data['base']}: simulation.fmi_version: "
                      f"{fmi_version_problem(base_sim['fmi_version'])}")
    bound = data.get("divergence_bound", DEFAULT_DIVERGENCE_BOUND)
    if not is_number(bound) or not math.isfinite(bound) or not 0 < bound <= 1e6:
        p.add("divergence_bound", f"must be a number > 0 and <= 1e6 [rad], got {bound!r}")
    grid = _grid(p, data)
    samples, seed, dists = _monte_carlo(p, data, grid)
    plants = parse_plants(p, data)
    sampled = set(grid) | {d.path for d in dists}
    for name_ in (plants.sampled if plants else []):
        if f"plant.{name_}" in sampled:
            p.add("plants", f"samples plant.{name_}, which the grid or monte_carlo also sets")
    combos = math.prod(len(v) for v in grid.values()) * samples * (plants.count if plants else 1)
    if combos > MAX_RUNS:
        p.add("grid" if grid else "monte_carlo.samples",
              f"gives {combos} runs (grid combinations x samples x plants); at most {MAX_RUNS} per sweep")
    p.raise_if_any()
    return SweepSpec(name=name, source=path, base=base, base_dir=base_dir, divergence_bound=float(bound),
                     grid=grid, samples=samples, seed=seed, distributions=dists,
                     description=str(data.get("description", "")), plants=plants,
                     base_file=path.parent / data["base"])


# -- expansion --------------------------------------------------------------
def _key(scenario: Dict[str, Any]) -> str:
    text = json.dumps(scenario, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def scenario_key(scenario: Dict[str, Any]) -> str:
    """The key of a run of ``scenario`` (its resolved TOML data) in a run table: a hash of its content."""
    return _key(scenario)


def _section_file(files: Optional[Mapping[str, Any]], section: str, controller_fmu: str):
    """The FmuFile behind a scenario section: ``files`` maps model names (or,
    for callers with one controller, "plant" / "controller") to FmuFiles."""
    if not files:
        return None
    if section in files:
        return files[section]
    return files.get({"plant": PLANT_FMU, "controller": controller_fmu}.get(section, ""))


def expand_with_fmus(spec: SweepSpec, fmu_paths: Mapping[str, Path]) -> List[Run]:
    """:func:`expand`, checking every run against the FMUs in ``fmu_paths``
    (FMI ``spec.fmi_version`` FMUs: one of the other version is an
    :class:`~heli_cosim.errors.FmuLoadError` naming it)."""
    with FmuSet(fmu_paths, spec.fmi_version) as fmus:
        files = {name: fmus.file(name) for name in (PLANT_FMU, *CONTROLLER_FMUS) if name in fmu_paths}
        return expand(spec, files)


def _nominal_values(spec: SweepSpec, files) -> Dict[str, float]:
    """The value each sampled key has without sampling: the base scenario's,
    else the FMU's declared start value."""
    p = Problems(str(spec.source))
    nominal: Dict[str, float] = {}
    for d in spec.distributions:
        try:
            value = keypaths.get(spec.base, d.path)
        except (KeyError, IndexError, TypeError):
            value = None
            section, _, name = d.path.partition(".")
            f = _section_file(files, section, spec.base.get("controller_fmu", DEFAULT_CONTROLLER))
            if f is not None and name in f.variables and f.variables[name].type in ("Real", "Integer"):
                value = float(f.variables[name].start)  # the model description's text
        if value is not None and not is_number(value):
            p.add(f'monte_carlo.parameters."{d.path}"', f"samples a number, but the base scenario's value there "
                                                         f"is {value!r}: only numbers can be drawn")
            continue
        if d.relative and value is None:
            p.add(f'monte_carlo.parameters."{d.path}"', "relative sampling needs a nominal value, and "
                                                         "neither the base scenario nor the FMU has one")
            continue
        nominal[d.path] = float(value) if value is not None else 0.0
    p.raise_if_any()
    return nominal


def expand(spec: SweepSpec, files: Optional[Mapping[str, Any]] = None) -> List[Run]:
    """All runs of a sweep, validated (every problem of every run at once).

    ``files`` (FmuFiles by model name, or ``{"plant": ..., "controller": ...}``)
    gives the nominal values of parameters the base scenario does not set,
    for relative sampling, and checks the overrides against the FMUs.
    """
    nominal = _nominal_values(spec, files)
    rng = np.random.default_rng(spec.seed)
    draws = np.empty((spec.samples, len(spec.distributions)))
    for j, d in enumerate(spec.distributions):
        draws[:, j] = (rng.uniform(d.a, d.b, spec.samples) if d.kind == "uniform"
                       else rng.normal(d.a, d.b, spec.samples))
    p = Problems(str(spec.source))
    plants = _plant_overlays(spec, files, p)
    p.raise_if_any()
    runs: List[Run] = []
    seen: Dict[str, int] = {}
    position = itertools.count()  # a run's number is its place in the expansion, valid or not
    for combo in itertools.product(*spec.grid.values()):
        for k, plant in enumerate(plants):
            for s in range(spec.samples):
                values = dict(zip(spec.grid, combo))
                for j, d in enumerate(spec.distributions):
                    x = float(draws[s, j])
                    values[d.path] = nominal[d.path] * (1.0 + x) if d.relative else nominal[d.path] + x
                if spec.plants is not None:
                    values[PLANT_SAMPLE] = k
                    values.update({f"plant.{n}": v for n, v in plant.items()})
                run = _resolve(spec, files, next(position), values, p)
                if run is None:
                    continue
                if run.key in seen:
                    p.add(f"run {run.index}", f"repeats run {seen[run.key]} exactly")
                    continue
                seen[run.key] = run.index
                runs.append(run)
    p.items = _merge_runs(p.items)
    p.raise_if_any()
    return runs


_RUN_NUMBER = re.compile(r" \(run (\d+)\)")
_SLOT = "\0run\0"  # where a problem named its run


def _merge_runs(problems: List[str]) -> List[str]:
    """The problems of a sweep's runs, a problem that several runs share
    (one of the base scenario, say) said once with the runs it applies to:
    ``FILE (runs 0-4): simulation.settle_time: ...``."""
    merged: Dict[str, List[int]] = {}
    for text in problems:
        m = _RUN_NUMBER.search(text)
        key = text if m is None else text[:m.start()] + _SLOT + text[m.end():]
        merged.setdefault(key, []).extend([] if m is None else [int(m.group(1))])
    out = []
    for key, numbers in merged.items():
        if len(numbers) <= 1:
            out.append(key.replace(_SLOT, f" (run {numbers[0]})") if numbers else key)
        else:
            out.append(key.replace(_SLOT, f" (runs {_ranges(numbers)})"))
    return out


def _ranges(numbers: List[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``0-2, 5``."""
    numbers = sorted(set(numbers))
    parts, first = [], numbers[0]
    for a, b in zip(numbers, numbers[1:] + [None]):
        if b != a + 1:
            parts.append(str(first) if first == a else f"{first}-{a}")
            first = b
    return ", ".join(parts)


def _plant_overlays(spec: SweepSpec, files, p: Problems) -> List[Dict[str, Any]]:
    """The ``[plant]`` overlay of each plant sample (one empty overlay without a ``[plants]`` table)."""
    if spec.plants is None:
        return [{}]
    plant_file = _section_file(files, "plant", DEFAULT_CONTROLLER)
    base = spec.base.get("plant", {}) if isinstance(spec.base.get("plant"), dict) else {}
    nominal, integers = {}, ()
    if plant_file is not None:
        spec.plants.check(p, plant_file)
        integers = tuple(n for n, v in plant_file.variables.items() if v.type == "Integer")
    for n in (spec.plants.parameters if spec.plants.samples else ()):
        value = base.get(n, plant_file.variables[n].start if plant_file is not None else None)
        if value is None:
            p.add("plants.spread", f"needs the nominal value of {n}: the base scenario does not set it and no "
                                   "plant FMU was given")
            return [{}]
        nominal[n] = float(value)
    return spec.plants.draw(nominal, integers)


def _resolve(spec: SweepSpec, files, index: int, values: Dict[str, Any], p: Problems) -> Optional[Run]:
    """The run with ``values`` set in the base scenario (:func:`~heli_cosim.scenario.derive`),
    validated; None (and the problems recorded) when it is not a valid scenario."""
    where = f"{spec.source} (run {index})"
    assign = {k: v for k, v in values.items() if k != PLANT_SAMPLE}
    try:
        scenario = derive(spec.base, assign=assign, angle_limit=spec.divergence_bound, where=where,
                          base_dir=spec.base_dir, default_name=spec.name)
        if spec.implementation is not None and scenario.controller_fmu in CONTROLLER_FMUS:
            scenario = derive(scenario, controller_fmu=twin_of(scenario.controller_fmu, spec.implementation))
        if files is not None:
            check_overrides(scenario, {s: _section_file(files, s, scenario.controller_fmu)
                                       for s in ("plant", "controller")})
    except InputError as exc:
        p.extend(exc.problems)
        return None
    if scenario.fmi_version != spec.fmi_version:
        p.add(f"run {index}", f"sets simulation.fmi_version = {scenario.fmi_version}: every run of a sweep runs on "
                              f"one FMI version (the base scenario's, {spec.fmi_version}, or --fmi)")
        return None
    return Run(index, _key(scenario.data), values, scenario.data, str(spec.base_dir), where)
