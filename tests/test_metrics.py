"""Metrics on synthetic records with known answers."""

import numpy as np
import pytest

from heli_cosim.master import COLUMNS
from heli_cosim.metrics import compute_metrics, format_table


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
