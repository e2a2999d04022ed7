"""Metrics on synthetic records with known answers."""

import math

import numpy as np
import pytest

from heli_cosim.master import COLUMNS
from heli_cosim.metrics import AXES, METRIC_UNITS, MetricsAccumulator, compute_metrics, format_table


def record(n=2001, dt=0.01):
    data = np.zeros(n, dtype=[(c, float) for c in COLUMNS])
    data["time"] = np.arange(n) * dt
    return data


def test_known_values():
    d = record()
    t = d["time"]
    d["e_pitch"] = np.where(t >= 10, 0.01 * np.sign(np.sin(7 * t) + 1e-9), 5.0)
    d["e_yaw"] = np.where(t >= 10, 0.002, 1.0)
    d["u_pitch"] = np.where(t >= 10, 30.0, 0.0)
    d["Vp"] = np.where(t >= 10, 24.0, 0.0)
    d["u_yaw"] = d["Vy"] = np.where(t >= 10, -3.0, 0.0)
    m = compute_metrics(d, 10.0)
    assert m["samples"] == 1001
    assert m["pitch"]["rms_error"] == pytest.approx(0.01)
    assert m["pitch"]["max_abs_error"] == pytest.approx(0.01)
    assert m["yaw"]["iae"] == pytest.approx(0.002 * 1001 * 0.01)
    assert m["pitch"]["saturated_fraction"] == 1.0 and m["yaw"]["saturated_fraction"] == 0.0
    assert m["pitch"]["rms_voltage"] == pytest.approx(24.0)
    assert m["pitch"]["peak_abs_u"] == 30.0
    text = format_table({"run": m})
    assert "RMS error [deg]" in text and "0.573" in text  # 0.01 rad in degrees


def test_no_samples_after_settle():
    m = compute_metrics(record(50), 10.0)
    assert m["pitch"]["rms_error"] is None


# -- every column against a hand-computed value ------------------------------------------------------
# A record of seven samples 0.5 s apart, settle time 1.0 s: the first two are
# ignored (their huge values would show in every metric), the third lies exactly
# on the settle time.  Pitch and yaw differ in every column, so a metric that
# reads the other axis's column is wrong.  Only the metrics named here are
# checked, so a metric added later changes none of these tests.
DT = 0.5
SETTLE = 1.0
SMALL = dict(
    e_pitch=[9.0, 9.0, 0.1, -0.2, 0.3, 0.0, -0.1],
    e_yaw=[9.0, 9.0, -0.05, 0.05, 0.02, 0.01, 0.0],
    Vp=[99.0, 99.0, 2.0, 2.0, 24.0, -24.0, 1.0],
    u_pitch=[99.0, 99.0, 20.0, 30.0, 24.0, -30.0, 1.0],  # |u| = 10 |v| (not wound up), 15 |v|, 24 ok, -30 clipped
    Vy=[99.0, 99.0, -1.0, 0.5, 3.0, 0.0, 4.0],
    u_yaw=[99.0, 99.0, -1.0, 0.5, 3.0, 0.0, -50.0],  # one wild sample: clipped and wound up (u = -50, sat 4)
    nn_pitch=[99.0, 99.0, 1.0, 2.0, 3.0, 4.0, 5.0],
    nn_yaw=[99.0, 99.0, -0.5, 0.0, 0.0, 0.0, 0.5],
)
EXPECTED = {
    "pitch": dict(rms_error=math.sqrt((0.01 + 0.04 + 0.09 + 0.0 + 0.01) / 5), max_abs_error=0.3,
                  iae=(0.1 + 0.2 + 0.3 + 0.0 + 0.1) * DT,
                  rms_voltage=math.sqrt((4 + 4 + 576 + 576 + 1) / 5), saturated_fraction=3 / 5,
                  peak_abs_u=30.0, windup_fraction=1 / 5, rms_nn=math.sqrt((1 + 4 + 9 + 16 + 25) / 5),
                  # steady sat(u) 2, 2, 24, -24, 1: changes 0, 22, -48, 25 (the 99 before the settle time pairs with none)
                  chatter=math.sqrt((0 + 22 ** 2 + 48 ** 2 + 25 ** 2) / 4)),
    "yaw": dict(rms_error=math.sqrt((0.0025 + 0.0025 + 0.0004 + 0.0001) / 5), max_abs_error=0.05,
                iae=(0.05 + 0.05 + 0.02 + 0.01) * DT,
                rms_voltage=math.sqrt((1 + 0.25 + 9 + 0 + 16) / 5), saturated_fraction=1 / 5,
                peak_abs_u=50.0, windup_fraction=1 / 5, rms_nn=math.sqrt(0.5 / 5),
                chatter=math.sqrt((1.5 ** 2 + 2.5 ** 2 + 3 ** 2 + 4 ** 2) / 4)),  # -1, 0.5, 3, 0, 4
}


def small_record(times=None):
    times = np.arange(7) * DT if times is None else np.asarray(times, dtype=float)
    d = record(len(times))
    d["time"] = times
    for name, values in SMALL.items():
        d[name] = values
    return d


def assert_metrics(m, expected=EXPECTED):
    for axis, values in expected.items():
        for key, value in values.items():
            assert m[axis][key] == pytest.approx(value, rel=1e-12, abs=1e-15), (axis, key)


def test_every_column_by_hand():
    m = compute_metrics(small_record(), SETTLE)
    assert m["samples"] == 5 and m["settle_time"] == SETTLE
    assert_metrics(m)


def test_windup_ratio_boundary():
    """|u| = 10 |sat(u)| is not wound up, 10.5 |sat(u)| is; 15 |sat(u)| is too."""
    d = record(3)
    d["Vp"] = [2.0, 2.0, 2.0]
    d["u_pitch"] = [20.0, 21.0, -30.0]
    m = compute_metrics(d, 0.0)
    assert m["pitch"]["windup_fraction"] == pytest.approx(2 / 3)
    assert m["pitch"]["saturated_fraction"] == 1.0 and m["yaw"]["windup_fraction"] == 0.0


@pytest.mark.parametrize("offset,samples", [(0.0, 5), (1e-13, 5), (-1e-13, 5), (1e-9, 4), (-1e-9, 5)],
                         ids=["on the sample", "float noise above", "float noise below", "just after",
                              "just before"])
def test_settle_time_boundary(offset, samples):
    """A sample at the settle time counts, also when float noise puts the settle time a hair after it."""
    m = compute_metrics(small_record(), SETTLE + offset)
    assert m["samples"] == samples
    if samples == 5:
        assert_metrics(m)
    else:
        assert m["pitch"]["max_abs_error"] == 0.3 and m["yaw"]["max_abs_error"] == 0.05


def test_iae_interval_is_read_from_the_data():
    """The IAE's rectangle width is the recording interval, t[1] - t[0], not a fixed value."""
    times = 2.0 + np.arange(7) * 0.25  # starts at 2 s: the interval is not t[1] itself
    m = compute_metrics(small_record(times), 2.5)
    assert m["pitch"]["iae"] == pytest.approx(0.7 * 0.25, rel=1e-12)
    assert m["yaw"]["iae"] == pytest.approx(0.13 * 0.25, rel=1e-12)


def test_one_sample_has_no_interval():
    d = small_record()[4:5]
    m = compute_metrics(d, 0.0)
    assert m["samples"] == 1
    assert m["pitch"]["iae"] == 0.0 and m["yaw"]["iae"] == 0.0  # no interval to integrate over
    assert m["pitch"]["rms_error"] == pytest.approx(0.3) and m["yaw"]["max_abs_error"] == pytest.approx(0.02)
    assert m["pitch"]["chatter"] == 0.0 and m["yaw"]["chatter"] == 0.0  # no pair of samples, no change


@pytest.mark.parametrize("sizes", [[1, 1, 5], [1, 0, 6], [2, 5], [0, 3, 0, 4], [7]],
                         ids=["one by one", "single then empty", "pair first", "empty chunks", "whole"])
def test_chunked_equals_whole(sizes):
    """A streamed record gives the metrics of the whole one; the interval is taken across the
    chunk boundary when the first chunk holds a single sample."""
    d = small_record(3.0 + np.arange(7) * DT)  # not from 0: the interval is no sample's time
    acc = MetricsAccumulator(3.0 + SETTLE)
    start = 0
    for n in sizes:
        acc.update(d[start:start + n])
        start += n
    m = acc.result()
    assert acc.dt == pytest.approx(DT)
    assert m["samples"] == 5
    assert_metrics(m)


def test_two_samples_give_the_interval():
    d = small_record(5.0 + np.arange(7) * DT)[3:5]
    m = compute_metrics(d, 0.0)
    assert m["pitch"]["iae"] == pytest.approx((0.2 + 0.3) * DT) and m["yaw"]["iae"] == pytest.approx(0.07 * DT)


def test_small_values_are_not_hidden_by_the_starting_maxima():
    """Errors and inputs all well below 1: the maxima are the data's, not a starting value."""
    d = record(3)
    d["e_pitch"], d["e_yaw"] = [1e-4, -3e-4, 2e-4], [0.0, -1e-5, 0.0]
    d["u_pitch"] = d["Vp"] = [0.1, -0.4, 0.2]
    d["u_yaw"] = d["Vy"] = [0.0, 0.05, -0.01]
    m = compute_metrics(d, 0.0)
    assert (m["pitch"]["max_abs_error"], m["yaw"]["max_abs_error"]) == (3e-4, 1e-5)
    assert (m["pitch"]["peak_abs_u"], m["yaw"]["peak_abs_u"]) == (0.4, 0.05)
    assert m["pitch"]["saturated_fraction"] == 0.0 and m["pitch"]["windup_fraction"] == 0.0


def test_given_interval_wins_over_the_data():
    acc = MetricsAccumulator(SETTLE, dt=0.1)
    for k in range(7):
        acc.update(small_record()[k:k + 1])
    m = acc.result()
    assert m["pitch"]["iae"] == pytest.approx(0.7 * 0.1) and m["yaw"]["iae"] == pytest.approx(0.13 * 0.1)


def test_no_samples_every_metric_none():
    m = compute_metrics(small_record(), 100.0)
    assert m["samples"] == 0
    for axis in ("pitch", "yaw"):
        assert set(METRIC_UNITS) <= set(m[axis])
        assert all(m[axis][k] is None for k in METRIC_UNITS)


def test_axes_and_units_name_the_recorded_columns():
    """Each axis reads its own columns (more may be added for new metrics)."""
    assert set(AXES) == {"pitch", "yaw"}
    assert {"e_pitch", "Vp", "u_pitch", "nn_pitch"} <= set(AXES["pitch"])
    assert {"e_yaw", "Vy", "u_yaw", "nn_yaw"} <= set(AXES["yaw"])
    assert not set(AXES["pitch"]) & set(AXES["yaw"])
    units = {"rms_error": "rad", "max_abs_error": "rad", "iae": "rad.s", "rms_voltage": "V",
             "saturated_fraction": "1", "peak_abs_u": "V", "windup_fraction": "1", "rms_nn": "rad/s2"}
    assert {k: METRIC_UNITS[k] for k in units} == units


def test_table_rows_by_hand():
    """Each row of the table, looked up by its label: errors in degrees, fractions in percent,
    '-' for a run without samples; every line padded to the same width."""
    m = compute_metrics(small_record(), SETTLE)
    empty = compute_metrics(small_record(), 100.0)
    text = format_table({"a": m, "b": empty})
    lines = text.splitlines()
    # two settle times: the heading names each run's
    assert lines[0].split() == ["metric", "(t", ">=", "1", "s", "/", "100", "s)", "a", "pitch", "a", "yaw", "b",
                                "pitch", "b", "yaw"]
    assert format_table({"a": m}).splitlines()[0].split()[:5] == ["metric", "(t", ">=", "1", "s)"]
    assert set(lines[1].replace(" ", "")) == {"-"}
    assert len({len(line) for line in lines}) == 1  # padded columns
    rms = next(line for line in lines if line.startswith("RMS error [deg] "))  # labels left-aligned,
    assert rms.endswith(" -")  # values right-aligned
    rows = {line[:line.index("  ")]: line[line.index("  "):].split() for line in lines[2:]}
    expect = {"RMS error [deg]": "rms_error", "max |error| [deg]": "max_abs_error", "IAE [deg s]": "iae"}
    for label, key in expect.items():
        assert rows[label] == [f"{math.degrees(EXPECTED['pitch'][key]):.4g}",
                               f"{math.degrees(EXPECTED['yaw'][key]):.4g}", "-", "-"], label
    for label, key, conv in [("RMS sat(u) [V]", "rms_voltage", 1.0), ("time saturated [%]", "saturated_fraction", 100.0),
                             ("peak |u| [V]", "peak_abs_u", 1.0), ("wound up [%]", "windup_fraction", 100.0)]:
        assert rows[label] == [f"{conv * EXPECTED['pitch'][key]:.4g}", f"{conv * EXPECTED['yaw'][key]:.4g}",
                               "-", "-"], label
