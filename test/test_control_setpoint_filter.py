"""The 2-DOF set-point filter (paper eq 13)."""

import math

import numpy as np
import pytest

from cryocooler_ros.control.setpoint_filter import SetpointFilter, a_from_time_constant, time_constant_from_a
from cryocooler_ros.errors import RangeError


def test_eq13_recursion_and_step_response():
    f = SetpointFilter(0.98, 1.2)
    f.reset(150.0)
    ys = [f.update(145.0) for _ in range(300)]
    n = np.arange(1, 301)
    expected = 145.0 + 5.0 * 0.98**n  # closed form of y[n] = a y[n-1] + (1-a) x
    assert np.allclose(ys, expected, atol=1e-9)


def test_time_constant_equivalence():
    assert time_constant_from_a(0.98, 1.0) == pytest.approx(49.5, abs=0.01)
    assert a_from_time_constant(time_constant_from_a(0.98, 1.2), 1.2) == pytest.approx(0.98)
    f = SetpointFilter.from_time_constant(60.0, 1.2)
    assert f.time_constant_s == pytest.approx(60.0)


def test_other_dt_keeps_time_constant():
    a, b = SetpointFilter(0.9, 1.0), SetpointFilter(0.9, 1.0)
    a.reset(0.0)
    b.reset(0.0)
    a.update(1.0)
    a.update(1.0)
    b.update(1.0, dt_s=2.0)
    assert b.output == pytest.approx(a.output)


def test_uninitialised_starts_at_input_and_reset():
    f = SetpointFilter(0.98, 1.2)
    assert f.output is None
    assert f.update(140.0) == 140.0
    f.reset(151.0)
    assert f.output == 151.0


@pytest.mark.parametrize("a", [-0.1, 1.0, math.nan, 2.0])
def test_bad_a_refused(a):
    with pytest.raises(RangeError, match="filter_a"):
        SetpointFilter(a, 1.0)
    f = SetpointFilter(0.5, 1.0)
    with pytest.raises(RangeError):
        f.set_a(a)
    assert f.a == 0.5
