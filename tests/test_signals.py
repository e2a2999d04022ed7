"""Signal kinds: values and analytic derivatives against finite differences."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heli_cosim.signals import Constant, FilteredStep, Sine, SmoothStep, Table, Zero


@pytest.mark.parametrize("signal", [
    Sine(((0.5, 1.0, 0.0),)),
    Sine(((-0.1, 0.5, 0.3), (-0.1, 0.2, 0.0)), offset=0.2),
    SmoothStep(0.0, 0.5, 1.0, 2.0),
    FilteredStep(0.1, 0.6, 1.0, 3.0),
], ids=["sine", "two sines", "smooth step", "filtered step"])
def test_derivatives_match_finite_differences(signal):
    t = np.linspace(0, 5, 50001)
    y, dy, ddy = signal.evaluate(t)
    keep = (np.abs(t - 1.0) > 1e-3)[5:-5]  # the filtered step's acceleration jumps at t = 1 s
    assert_allclose(np.gradient(y, t)[5:-5][keep], dy[5:-5][keep], atol=1e-6)
    assert_allclose(np.gradient(dy, t)[5:-5][keep], ddy[5:-5][keep], atol=2e-4)  # FD error at kinks


def test_paper_reference_values():
    s = Sine(((np.pi / 18, 1.0, 0.0),))
    y, dy, ddy = s.evaluate(np.array([np.pi / 2]))
    assert_allclose([y[0], dy[0], ddy[0]], [np.pi / 18, 0.0, -np.pi / 18], atol=1e-15)


def test_smooth_step_endpoints_and_continuity():
    s = SmoothStep(0.1, 0.6, 2.0, 1.5)
    y, dy, ddy = s.evaluate(np.array([0.0, 2.0, 2.75, 3.5, 10.0]))
    assert_allclose(y, [0.1, 0.1, 0.35, 0.6, 0.6], atol=1e-15)
    assert_allclose(dy[[0, 1, 3, 4]], 0.0, atol=1e-15)
    assert dy[2] == pytest.approx(0.5 * 30 * 0.25 * 0.25 / 1.5)  # peak rate 15/8 * span / T


def test_table_interpolates_and_differentiates():
    t = np.linspace(0, 2, 201)
    table = Table.from_columns(t, t ** 2)
    y, dy, ddy = table.evaluate(np.array([0.505, 1.0, 5.0]))
    assert y[0] == pytest.approx(0.505 ** 2, abs=1e-4)
    assert dy[1] == pytest.approx(2.0, abs=1e-9)
    assert y[2] == pytest.approx(4.0)  # held after the end
    assert ddy[1] == pytest.approx(2.0, abs=1e-6)


def test_constant_and_zero():
    t = np.arange(3.0)
    assert_allclose(Constant(0.3).evaluate(t)[0], 0.3)
    assert not any(a.any() for a in Zero().evaluate(t))


def test_filtered_step_is_the_filter_response():
    s = FilteredStep(0.0, 1.0, 2.0, 4.0)
    y, dy, ddy = s.evaluate(np.array([0.0, 2.0, 2.25, 10.0]))
    assert_allclose(y, [0.0, 0.0, 1 - 2 * np.exp(-1), 1.0], atol=1e-12)
    assert dy[1] == 0.0 and ddy[1] == pytest.approx(16.0)  # the acceleration jumps to span w^2
