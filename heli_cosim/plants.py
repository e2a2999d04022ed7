"""Plant samples: the one way sweep and tuning files state plant uncertainty.

A ``[plants]`` table (documented in ``scenarios/sweeps/README.md`` and
``scenarios/tuning/README.md``) describes a set of plants around a base
scenario's plant::

    [plants]
    samples = 9          # plants drawn besides the base plant
    seed = 11
    nominal = true       # plant 0 is the base scenario's plant itself
    spread = 0.2         # each of `parameters` uniform within +-20 % of its nominal value
    parameters = ["Jp", "Jy", "Ma", "Dp", "Dy", "la", "Kpp", "Kpy", "Kyp", "Kyy"]

    [plants.ranges]      # any plant parameter, drawn uniformly in [low, high] (absolute)
    thrust_time_constant = [0.0, 0.1]   # s
    noise_std = [0.0, 3e-4]             # rad
    noise_seed = [1, 100000]            # an Integer parameter (written as integers): a whole number

    [plants.choices]     # any plant parameter, one of the values, uniformly
    encoder_counts_pitch = [2048, 4096]

The nominal value of a spread parameter is the base scenario's ``[plant]``
value when it sets one, else the plant FMU's declared start value.  Draws
come from one numpy generator seeded by ``seed``, in a fixed order (the
spread factors first, as a ``samples x parameters`` array, then each range,
then each choice, in file order), so a file gives the same plants on every
machine.  Values are checked against the plant FMU's declared ranges before
anything runs.  Nothing here runs a simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from .names import PHYSICAL_PARAMETERS
from .validation import INT32_MAX, Problems, check_value, is_number

__all__ = ["PlantSpec", "parse_plants", "MAX_PLANTS"]

MAX_PLANTS = 1000  # plant samples of one file
_KEYS = ("samples", "seed", "nominal", "spread", "parameters", "ranges", "choices")


@dataclass(frozen=True)
class PlantSpec:
    """A validated ``[plants]`` table."""

    samples: int = 0
    seed: int = 0
    nominal: bool = True
    spread: float = 0.2  # relative half-width of the physical parameters' factors
    parameters: Tuple[str, ...] = PHYSICAL_PARAMETERS
    ranges: Dict[str, Tuple[float, float]] = field(default_factory=dict)
    choices: Dict[str, Tuple[Any, ...]] = field(default_factory=dict)
    # The ranges written with a decimal point (an Integer parameter's is refused by check);
    # not part of what the plants are (identity), so fingerprints of earlier studies stand.
    float_ranges: Tuple[str, ...] = field(default=(), compare=False)

    def identity(self) -> Dict[str, Any]:
        """What the plants are (the fields that decide the draws): a study's fingerprint hashes this."""
        return {k: v for k, v in self.__dict__.items() if k != "float_ranges"}

    @property
    def count(self) -> int:
        """How many plants :meth:`draw` gives."""
        return self.samples + int(self.nominal)

    @property
    def sampled(self) -> List[str]:
        """The plant parameters a drawn plant sets, in draw order."""
        return (list(self.parameters) if self.samples else []) + list(self.ranges) + list(self.choices)

    def draw(self, nominal: Mapping[str, float], integers: Tuple[str, ...] = ()) -> List[Dict[str, Any]]:
        """The plants' ``[plant]`` overlays: ``{}`` for the base plant (when
        ``nominal``), then ``samples`` drawn ones.  ``nominal`` maps each
        spread parameter to its nominal value; ``integers`` names the
        parameters the plant FMU declares as Integer (drawn whole)."""
        rng = np.random.default_rng(self.seed)
        factors = rng.uniform(1 - self.spread, 1 + self.spread, (self.samples, len(self.parameters)))
        plants: List[Dict[str, Any]] = [{n: float(nominal[n]) * float(f) for n, f in zip(self.parameters, row)}
                                        for row in factors]
        for name, (low, high) in self.ranges.items():
            if name in integers:
                values = rng.integers(int(low), int(high), self.samples, endpoint=True)
                column = [int(v) for v in values]
            else:
                column = [float(v) for v in rng.uniform(low, high, self.samples)]
            for plant, value in zip(plants, column):
                plant[name] = value
        for name, options in self.choices.items():
            picks = rng.integers(0, len(options), self.samples)
            for plant, k in zip(plants, picks):
                plant[name] = options[int(k)]
        return ([{}] if self.nominal else []) + plants

    def check(self, p: Problems, plant_file, path: str = "plants") -> None:
        """Every sampled name is a parameter of ``plant_file`` (an
        :class:`~heli_cosim.fmu.FmuFile`) and every value it can take lies in
        the parameter's declared range and type."""
        params = {n: plant_file.variables[n] for n in plant_file.names("parameter")}
        for section, table in (("ranges", self.ranges), ("choices", self.choices)):
            for name, values in table.items():
                where = f"{path}.{section}.{name}"
                if name not in params:
                    p.add(where, f"{plant_file.model_identifier} has no parameter {name!r}")
                    continue
                var = params[name]
                if section == "ranges" and var.type not in ("Real", "Integer"):
                    p.add(where, f"a {var.type} parameter cannot be drawn from a range; list its values under "
                                 f"{path}.choices")
                    continue
                if section == "ranges":  # read as floats: what counts is how they were written
                    fractional = any(v != int(v) for v in values)
                    floats = ", ".join(repr(v) for v in values) if name in self.float_ranges or fractional else ""
                else:
                    floats = ", ".join(repr(v) for v in values if not isinstance(v, int) or isinstance(v, bool))
                if var.type == "Integer" and floats:
                    # A float is drawn as a float and refused by the FMU's Integer later, once per plant:
                    # say it here, once, at its key.
                    which = "low and high" if section == "ranges" else "values"
                    p.add(where, f"{name} is an Integer parameter: write its {which} as integers (without a decimal "
                                 f"point), got {floats}")
                    continue
                for v in values:
                    message = check_value(var, int(v) if section == "ranges" and var.type == "Integer" else v)
                    if message:
                        p.add(where, f"{name} {message}")
                        break


def parse_plants(p: Problems, data: Mapping[str, Any], key: str = "plants") -> Optional[PlantSpec]:
    """The ``[plants]`` table of ``data`` (None when absent), every problem
    recorded in ``p`` with its key path."""
    if key not in data:
        return None
    t = p.table(data, key, "", what="a table (samples, seed, nominal, spread, parameters, ranges, choices)")
    if t is None:
        return None
    p.unknown_keys(t, _KEYS, key)
    n_before = len(p)
    samples = p.integer(t, "samples", key, default=0, minimum=0, maximum=MAX_PLANTS)
    seed = p.integer(t, "seed", key, default=0, minimum=0, maximum=2 ** 63 - 1)
    nominal = p.boolean(t, "nominal", key, default=True)
    spread = p.number(t, "spread", key, default=0.2, nonnegative=True)
    if spread is not None and spread >= 1.0:
        p.add(f"{key}.spread", f"must be below 1 (a relative half-width), got {spread!r}")
    names = t.get("parameters", list(PHYSICAL_PARAMETERS))
    if not isinstance(names, list) or not names:
        p.add(f"{key}.parameters", "must be a non-empty array of physical plant parameters from "
                                   f"{', '.join(PHYSICAL_PARAMETERS)}")
        names = []
    for i, n in enumerate(names):
        if n not in PHYSICAL_PARAMETERS:
            p.add(f"{key}.parameters[{i}]", f"{n!r} is not one of the physical plant parameters "
                                            f"{', '.join(PHYSICAL_PARAMETERS)}")
        elif n in names[:i]:
            p.add(f"{key}.parameters[{i}]", f"{n!r} is listed twice")
    ranges: Dict[str, Tuple[float, float]] = {}
    float_ranges: List[str] = []
    for name, pair in (p.table(t, "ranges", key, default={}, what="a table of NAME = [low, high]") or {}).items():
        where = f"{key}.ranges.{name}"
        if not isinstance(pair, list) or len(pair) != 2 or not all(is_number(v) for v in pair):
            p.add(where, f"must be [low, high] (two numbers), got {pair!r}")
            continue
        holder = {"low": pair[0], "high": pair[1]}
        low, high = p.number(holder, "low", where), p.number(holder, "high", where)
        if low is None or high is None:
            continue
        if not low <= high:
            p.add(where, f"low ({low!r}) must not be above high ({high!r})")
            continue
        ranges[name] = (low, high)
        if any(isinstance(v, float) for v in pair):
            float_ranges.append(name)
    choices: Dict[str, Tuple[Any, ...]] = {}
    for name, values in (p.table(t, "choices", key, default={}, what="a table of NAME = [values]") or {}).items():
        where = f"{key}.choices.{name}"
        if not isinstance(values, list) or not values or \
                not all(isinstance(v, (bool, int, float)) for v in values) or \
                any(isinstance(v, int) and not isinstance(v, bool) and abs(v) > INT32_MAX for v in values):
            p.add(where, f"must be a non-empty array of numbers or booleans, got {values!r}")
            continue
        choices[name] = tuple(values)
    for name in set(ranges) & set(choices):
        p.add(f"{key}.choices.{name}", "is also drawn from a range")
    for name in (set(ranges) | set(choices)) & set(names if samples else []):
        p.add(f"{key}.ranges.{name}" if name in ranges else f"{key}.choices.{name}",
              f"is also sampled by {key}.spread")
    if samples == 0 and (ranges or choices):
        p.add(f"{key}.samples", "is 0, so the ranges and choices draw nothing; set samples >= 1")
    if nominal is False and not samples:
        p.add(key, "no plant: nominal = false and samples = 0")
    if len(p) > n_before:
        return None
    return PlantSpec(samples=samples, seed=seed, nominal=nominal, spread=spread, parameters=tuple(names),
                     ranges=ranges, choices=choices, float_ranges=tuple(float_ranges))
