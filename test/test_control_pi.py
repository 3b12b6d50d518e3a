"""Discrete PI core: gains, anti-windup at saturation, stored integral, bad input."""

import math

import pytest

from cryocooler_ros.control.gains import AntiWindup, PIGains
from cryocooler_ros.control.pi import PIController
from cryocooler_ros.errors import RangeError


def make(strategy="back_calculation", kp=2.0, ki=0.5, lo=0.0, hi=10.0, tt=5.0):
    return PIController(PIGains(kp, ki), output_min=lo, output_max=hi, antiwindup=strategy, tracking_time_s=tt)


def test_gains_validate_explains():
    assert PIGains(1.0, 0.0).validate().integral_time_s == math.inf
    assert PIGains(10.0, 0.3).integral_time_s == pytest.approx(10.0 / 0.3)
    with pytest.raises(RangeError, match=r"kp.*negative"):
        PIGains(-1.0, 0.3).validate()
    with pytest.raises(RangeError, match=r"ki.*not finite"):
        PIGains(1.0, math.nan).validate()


def test_antiwindup_parse_lists_valid_names():
    assert AntiWindup.parse("conditional") is AntiWindup.CONDITIONAL
    with pytest.raises(RangeError) as err:
        AntiWindup.parse("clamp")
    for name in ("none", "back_calculation", "conditional"):
        assert name in str(err.value)


def test_pi_law_proportional_then_integral():
    pi = make(kp=2.0, ki=0.5)
    u0 = pi.update(1.0, 2.0, 1.0)  # e = 1: u = Kp*e + I(=0), then I += Ki*e*dt
    assert u0 == pytest.approx(2.0)
    assert pi.integral == pytest.approx(0.5)
    u1 = pi.update(1.0, 2.0, 2.0)
    assert u1 == pytest.approx(2.5)
    assert pi.integral == pytest.approx(1.5)


def test_action_sign_reverses_error():
    pi = PIController(PIGains(1.0, 0.0), output_min=-5, output_max=5, action=-1.0)
    assert pi.update(3.0, 1.0, 1.0) == pytest.approx(2.0)


def run_saturated(strategy, steps=200):
    pi = make(strategy, kp=2.0, ki=0.5, hi=10.0)
    for _ in range(steps):
        pi.update(0.0, 100.0, 1.0)  # e = 100: far beyond the limit
    return pi


@pytest.mark.parametrize("strategy", ["back_calculation", "conditional"])
def test_antiwindup_active_at_saturation(strategy):
    pi = run_saturated(strategy)
    assert pi.saturated and pi.antiwindup_active
    wound = run_saturated("none")
    assert wound.saturated and not wound.antiwindup_active
    assert wound.integral == pytest.approx(200 * 0.5 * 100.0)
    # with anti-windup the integral stays near the limit instead of growing without bound
    assert pi.integral < 0.05 * wound.integral


def test_back_calculation_integral_tracks_limit():
    pi = run_saturated("back_calculation")
    # fixed point of I += Ki*e*dt + dt/Tt*(hi - Kp*e - I): I = hi - Kp*e + Tt*Ki*e
    assert pi.integral == pytest.approx(10.0 - 2.0 * 100.0 + 5.0 * 0.5 * 100.0, rel=1e-6)


def test_antiwindup_recovers_faster_than_windup():
    def samples_until_unsaturated(strategy):
        pi = run_saturated(strategy, steps=100)
        for n in range(1, 100000):
            if pi.update(10.0, 9.0, 1.0) < pi.limits[1]:  # error reversed
                return n
        return math.inf

    fast = max(samples_until_unsaturated("back_calculation"), samples_until_unsaturated("conditional"))
    assert fast < 20
    assert samples_until_unsaturated("none") > 5 * fast


def test_conditional_integrates_when_error_leads_out_of_saturation():
    pi = make("conditional", kp=0.01, ki=0.5, hi=10.0)
    for _ in range(50):
        pi.update(0.0, 100.0, 1.0)
    assert pi.saturated and pi.antiwindup_active
    before = pi.integral
    pi.update(10.0, 9.0, 1.0)  # still saturated, but the error now leads out: integrate normally
    assert pi.saturated and not pi.antiwindup_active
    assert pi.integral == pytest.approx(before - 0.5)


def test_gain_change_is_bumpless():
    pi = make(kp=2.0, ki=0.5)
    for _ in range(5):
        u = pi.update(1.0, 2.0, 1.0)
    pi.set_gains(PIGains(7.0, 0.9))
    # same error as the last sample: the output continues as if only integration had happened
    expected = u + 0.5 * 1.0  # the integral advanced once with the old Ki after the last output
    assert pi.update(1.0, 2.0, 1.0) == pytest.approx(expected)


def test_bad_gains_keep_old_ones():
    pi = make(kp=2.0, ki=0.5)
    with pytest.raises(RangeError):
        pi.set_gains(PIGains(math.inf, 0.1))
    assert pi.gains == PIGains(2.0, 0.5)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_never_reaches_integrator(bad):
    pi = make()
    pi.update(1.0, 2.0, 1.0)
    before = (pi.integral, pi.output, pi.error)
    for args in ((bad, 2.0, 1.0), (1.0, bad, 1.0), (1.0, 2.0, bad), (1.0, 2.0, -1.0)):
        with pytest.raises(RangeError):
            pi.update(*args)
        assert (pi.integral, pi.output, pi.error) == before


def test_dt_zero_returns_last_output():
    pi = make()
    u = pi.update(1.0, 2.0, 1.0)
    assert pi.update(5.0, 0.0, 0.0) == u


def test_rebase_sets_output():
    pi = make(kp=2.0, ki=0.5)
    pi.rebase(1.0, 3.0, 7.0)
    assert pi.update(1.0, 3.0, 1.0) == pytest.approx(7.0)


def test_limits_checked():
    with pytest.raises(RangeError, match="output_min < output_max"):
        make(lo=1.0, hi=1.0)
    with pytest.raises(RangeError, match="tracking_time_s"):
        make(tt=0.0)
