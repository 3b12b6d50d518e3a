"""Step-response metrics against analytic signals."""

import math

import numpy as np
import pytest

from cryocooler_ros.control.metrics import disturbance_info, step_info
from cryocooler_ros.errors import RangeError

DT = 0.01


def second_order(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


def test_second_order_underdamped_from_offset_stepping_down():
    zeta, wn = 0.3, 0.5
    t = np.arange(0, 200, DT)
    y0, step = 151.0, -5.0
    y = y0 + step * second_order(t, zeta, wn)
    t_shift = t + 30.0  # step at t = 30 s
    info = step_info(t_shift, y, t0_s=30.0, final=y0 + step)
    wd = wn * math.sqrt(1 - zeta**2)
    assert info["peak_time_s"] == pytest.approx(math.pi / wd, abs=DT)
    overshoot = 5.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert info["overshoot_k"] == pytest.approx(overshoot, rel=1e-4)
    # 2 % settling: the envelope bound 4/(zeta wn) is an upper bound; check against a brute-force search
    outside = np.flatnonzero(np.abs(y - (y0 + step)) > 0.02 * 5.0)
    assert info["settling_time_s"] == pytest.approx(t[outside[-1] + 1], abs=DT)
    assert info["settling_time_s"] < 4 / (zeta * wn)
    assert info["band_k"] == pytest.approx(0.1)


def test_first_order_no_overshoot_settling():
    tau = 20.0
    t = np.arange(0, 400, DT)
    y = 140.0 + 6.0 * (1 - np.exp(-t / tau))
    info = step_info(t, y, final=146.0)
    assert info["overshoot_k"] == 0.0
    assert info["settling_time_s"] == pytest.approx(-tau * math.log(0.02), abs=2 * DT)
    assert info["rise_time_s"] == pytest.approx(tau * math.log(9), abs=2 * DT)
    with_band = step_info(t, y, final=146.0, band_k=0.6)
    assert with_band["settling_time_s"] == pytest.approx(-tau * math.log(0.1), abs=2 * DT)


def test_not_settled_is_nan():
    t = np.arange(0, 10, DT)
    info = step_info(t, 1 - np.exp(-t / 100.0), final=1.0, initial=0.0)
    assert math.isnan(info["settling_time_s"])


def test_disturbance_pulse_analytic():
    # deviation of a first-order lag to a rectangular pulse of height 1 K (steady) and duration d
    tau, d = 10.0, 15.0
    t = np.arange(0, 200, DT)
    dev = np.where(t < d, 1 - np.exp(-t / tau), (1 - math.exp(-d / tau)) * np.exp(-(t - d) / tau))
    y = 146.0 + dev
    info = disturbance_info(t + 100.0, y, t0_s=100.0, band_k=0.1)
    peak = 1 - math.exp(-d / tau)
    assert info["peak_k"] == pytest.approx(peak, abs=1e-3)
    assert info["peak_time_s"] == pytest.approx(d, abs=DT)
    back = d + tau * math.log(peak / 0.1)
    assert info["settling_time_s"] == pytest.approx(back, abs=2 * DT)
    assert info["return_time_s"] == pytest.approx(back, abs=2 * DT)
    assert info["reference_k"] == 146.0


def test_disturbance_undershoot_counts_for_settling():
    t = np.arange(0, 100, 0.1)
    y = np.where(t < 10, 0.0, np.where(t < 20, 1.0, np.where(t < 25, 0.0, np.where(t < 40, -0.5, 0.0))))
    info = disturbance_info(t, y, band_k=0.1)
    assert info["peak_k"] == 1.0 and info["peak_time_s"] == pytest.approx(10.0)
    assert info["return_time_s"] == pytest.approx(20.0)
    assert info["settling_time_s"] == pytest.approx(40.0)


def test_bad_input():
    with pytest.raises(RangeError):
        step_info([0, 1, 2], [1, 1, 1])
    with pytest.raises(RangeError):
        step_info([0, 1, 1], [0, 1, 2])
    with pytest.raises(RangeError):
        disturbance_info([0, 1], [0, math.nan], band_k=0.1)
