"""The verdict: every kind, from hand-made metrics, at and beyond its thresholds."""

import math

import numpy as np
import pytest

from heli_cosim.master import RunResult, RunStatus
from heli_cosim.metrics import compute_metrics
from heli_cosim.names import COLUMNS
from heli_cosim.verdict import CHATTER_SHARE, SATURATED_SHARE, WOUND_UP_SHARE, verdict


def record(n=1001, e=0.001, v=None, u=None):
    """A steady record of n samples every 10 ms: error e [rad] on both axes, voltages v, demands u."""
    data = np.zeros(n, dtype=[(c, float) for c in COLUMNS])
    data["time"] = 10.0 + np.arange(n) * 0.01
    data["e_pitch"] = data["e_yaw"] = e
    for name, values in (("Vp", v), ("Vy", v), ("u_pitch", u if u is not None else v),
                         ("u_yaw", u if u is not None else v)):
        data[name] = 5.0 if values is None else values
    return data


def judged(data, status=RunStatus.OK, error=None, s_max=24.0):
    result = RunResult(None, data, status, error, 1.0, 1000)
    return verdict(result, compute_metrics(data, 10.0), s_max)


def test_a_smooth_unsaturated_run_tracks():
    v = 5.0 * np.sin(np.arange(1001) * 0.01)
    out = judged(record(v=v))
    assert out.kind == "tracks" and out.text.startswith("tracks: RMS error 0.0573° pitch / 0.0573° yaw")
    assert "saturated 0 % of the time" in out.text


@pytest.mark.parametrize("share,kind", [(SATURATED_SHARE - 0.01, "tracks"), (SATURATED_SHARE + 0.01, "saturates")],
                         ids=["below the threshold", "above it"])
def test_saturated_most_of_the_steady_samples_is_not_tracking(share, kind):
    n = 1001
    v = np.full(n, 10.0)
    v[: int(round(share * n))] = 24.0  # one block at the bound: saturated, but no chatter
    u = v.copy()
    u[v == 24.0] = 30.0
    out = judged(record(n, v=v, u=u))
    assert out.kind == kind, out.text
    if kind == "saturates":
        pct = f"{100 * round(share * n) / n:.3g} %"
        assert out.text.startswith(f"saturates: the applied voltage sits at ±24 V in {pct} / {pct} of the samples")


def test_bang_bang_chatters_whatever_the_error():
    v = np.where(np.arange(1001) % 2, 24.0, -24.0)
    out = judged(record(v=v, u=3 * v, e=1e-5))
    assert out.kind == "chatters" and "jumps by 48 V / 48 V RMS" in out.text and "±24 V in 100 % / 100 %" in out.text


def test_the_chatter_threshold_scales_with_s_max():
    v = 7.0 * np.where(np.arange(1001) % 2, 1.0, -1.0)  # jumps of 14 V
    assert judged(record(v=v), s_max=24.0).kind == "chatters"  # 14 V > 0.5 x 24 V
    assert judged(record(v=v), s_max=100.0).kind == "tracks"  # 14 V < 0.5 x 100 V
    assert CHATTER_SHARE * 24.0 == pytest.approx(12.0)


def test_wound_up_comes_first():
    v = np.full(1001, 24.0)
    out = judged(record(v=v, u=1e4 * np.ones(1001)))
    assert WOUND_UP_SHARE < 1.0 and out.kind == "wound_up" and "S_max = 24 V in 100 %" in out.text


@pytest.mark.parametrize("status,word", [(RunStatus.DIVERGED, "diverged"), (RunStatus.FMI_ERROR, "fmi error"),
                                         (RunStatus.INTERRUPTED, "interrupted")])
def test_a_run_that_ended_early_is_named_by_its_status_once(status, word):
    out = judged(record(), status, "|theta| or |phi| exceeded angle_limit = 1 rad at t = 3 s")
    assert out.kind == status.value and out.text == f"{word}: |theta| or |phi| exceeded angle_limit = 1 rad at t = 3 s"


def test_no_steady_sample_is_a_failure_to_judge():
    data = record()
    data["time"] = 0.0
    out = judged(data)
    assert out.kind == "failed" and math.isfinite(len(out.text))
