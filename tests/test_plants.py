"""The [plants] table: parsing with key paths, the draw, the check against the plant FMU."""

import numpy as np
import pytest

from heli_cosim.errors import InputError
from heli_cosim.fmu import FmuFile
from heli_cosim.plants import PlantSpec, parse_plants
from heli_cosim.validation import Problems

NOMINAL = {"Jp": 0.0215, "Jy": 0.0237, "Ma": 1.075, "Dp": 0.0071, "Dy": 0.022, "la": 0.002, "Kpp": 0.0011,
           "Kpy": 0.0021, "Kyp": -0.0027, "Kyy": 0.0022}


def parse(table):
    p = Problems("t.toml")
    spec = parse_plants(p, {"plants": table})
    if p.items:
        raise InputError(p.items)
    return spec


def test_the_draw_is_the_base_plant_then_seeded_samples_within_their_ranges():
    spec = parse({"samples": 50, "seed": 4, "spread": 0.2, "parameters": ["Kpp", "Kyp"],
                  "ranges": {"thrust_time_constant": [0.0, 0.1], "noise_seed": [1, 9]},
                  "choices": {"encoder_counts_pitch": [1024, 4096]}})
    plants = spec.draw(NOMINAL, integers=("noise_seed", "encoder_counts_pitch"))
    assert spec.count == len(plants) == 51 and plants[0] == {}
    kpp = np.array([p["Kpp"] for p in plants[1:]])
    kyp = np.array([p["Kyp"] for p in plants[1:]])
    assert np.all((0.8 * 0.0011 <= kpp) & (kpp <= 1.2 * 0.0011))
    assert np.all((1.2 * -0.0027 <= kyp) & (kyp <= 0.8 * -0.0027))  # a factor keeps the sign
    lags = [p["thrust_time_constant"] for p in plants[1:]]
    assert min(lags) >= 0.0 and max(lags) <= 0.1 and np.std(lags) > 0.02
    seeds = {p["noise_seed"] for p in plants[1:]}
    assert seeds <= set(range(1, 10)) and len(seeds) > 3 and all(isinstance(s, int) for s in seeds)
    assert {p["encoder_counts_pitch"] for p in plants[1:]} == {1024, 4096}
    # the same file gives the same plants; another seed others
    assert spec.draw(NOMINAL, ("noise_seed", "encoder_counts_pitch")) == plants
    other = parse({"samples": 50, "seed": 5, "parameters": ["Kpp", "Kyp"]})
    assert [p["Kpp"] for p in other.draw(NOMINAL)[1:]] != list(kpp)


def test_factors_apply_to_the_nominal_values_given():
    spec = parse({"samples": 3, "seed": 1, "spread": 0.5, "parameters": ["Jp"], "nominal": False})
    a = spec.draw({"Jp": 1.0})
    b = spec.draw({"Jp": 2.0})
    assert len(a) == 3 and [2 * x["Jp"] for x in a] == [x["Jp"] for x in b]


def test_the_old_tuning_spelling_draws_the_old_plants():
    """samples / seed / spread / parameters as the first tuning files wrote them."""
    spec = parse({"samples": 9, "seed": 11, "spread": 0.2})
    rng = np.random.default_rng(11)
    factors = rng.uniform(0.8, 1.2, (9, 10))
    plants = spec.draw(NOMINAL)
    assert plants[0] == {} and plants[1]["Jy"] == NOMINAL["Jy"] * factors[0, 1]


@pytest.mark.parametrize("table,expect", [
    ({"samples": -1}, "plants.samples: must be an integer from 0 to 1000"),
    ({"spread": 1.5}, "plants.spread: must be below 1"),
    ({"parameters": ["Jp", "warp"]}, "plants.parameters[1]: 'warp' is not one of the physical plant parameters"),
    ({"samples": 2, "ranges": {"noise_std": [3e-4]}}, "plants.ranges.noise_std: must be [low, high]"),
    ({"samples": 2, "ranges": {"noise_std": [3e-4, 1e-4]}}, "plants.ranges.noise_std: low (0.0003) must not be above"),
    ({"samples": 2, "ranges": {"noise_std": [0.0, float("nan")]}}, "plants.ranges.noise_std.high: must be finite"),
    ({"samples": 2, "choices": {"encoder_counts_pitch": []}}, "plants.choices.encoder_counts_pitch: must be a non-empty"),
    ({"samples": 2, "ranges": {"Kpp": [0.001, 0.002]}}, "plants.ranges.Kpp: is also sampled by plants.spread"),
    ({"ranges": {"noise_std": [0.0, 1e-4]}}, "plants.samples: is 0"),
    ({"samples": 1, "colour": 3}, "plants.colour: unknown key"),
], ids=["negative samples", "spread >= 1", "unknown parameter", "one bound", "low > high", "nan", "no choice",
        "twice", "nothing drawn", "unknown key"])
def test_bad_tables_name_the_key(table, expect):
    with pytest.raises(InputError) as info:
        parse(table)
    assert any(expect in m and m.startswith("t.toml: ") for m in info.value.problems), info.value.problems


@pytest.mark.parametrize("section,name,values,expect", [
    ("ranges", "thrust_time_constant", [-0.01, 0.1], "thrust_time_constant must be >= 0"),
    ("ranges", "noise_std", [0.0, 1e300], None),
    ("ranges", "warp", [0.0, 1.0], "HeliPlant has no parameter 'warp'"),
    ("ranges", "noise_seed", [1.5, 3.0], "Integer parameter"),
    ("choices", "encoder_counts_yaw", [8192, -4], "encoder_counts_yaw must be >= 0"),
    ("choices", "pitch_stops", [0, 1], None),
], ids=["negative lag", "huge noise is the user's business", "unknown", "fractional integer", "negative counts",
        "flags"])
def test_values_are_checked_against_the_plant_fmu(plant_file, section, name, values, expect):
    spec = PlantSpec(samples=1, **{section: {name: tuple(values)}})
    p = Problems("t.toml")
    spec.check(p, plant_file)
    if expect is None:
        assert not p.items
    else:
        assert any(m.startswith(f"t.toml: plants.{section}.{name}: ") and expect in m for m in p.items), p.items
