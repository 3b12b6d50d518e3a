"""Load profiles: values sample by sample on discrete grids, the edge convention, next_change_s, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.load.profiles import (
    ConstantLoad,
    Pulse,
    PulseTrain,
    Ramp,
    Schedule,
    ScheduleStep,
    profile_from_dict,
    profile_to_dict,
)

# Sample periods (s) a node may use; k*dt is computed in float, as a node computing its sample times would.
GRIDS_S = (0.1, 0.02, 1.2, 0.05, 0.3)


def grid(dt_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n)
    return k, k * dt_s


@pytest.mark.parametrize("dt_s", GRIDS_S)
def test_pulse_matches_integer_reference_on_grid(dt_s):
    k0, kw, amp, base = 37, 45, 0.2205, 0.05
    pulse = Pulse(amplitude_w=amp, width_s=kw * dt_s, start_s=k0 * dt_s)
    k, t = grid(dt_s, 200)
    got = np.array([pulse.load_w(float(x), base) for x in t])
    expected = base + amp * ((k >= k0) & (k < k0 + kw))
    np.testing.assert_array_equal(got, expected)


def test_pulse_edge_convention_exact():
    pulse = Pulse(amplitude_w=0.5, width_s=45.0, start_s=10.0)
    assert pulse.added_w(10.0) == 0.5  # t0 is inside
    assert pulse.added_w(10.0 - 1e-9) == 0.0  # 1 ns before t0 is outside
    assert pulse.added_w(55.0 - 1e-9) == 0.5  # 1 ns before t0 + w is inside
    assert pulse.added_w(55.0) == 0.0  # t0 + w is outside
    # float error (0.1 + 0.2 = 0.30000000000000004, 0.7 - 0.4 = 0.29999999999999993) does not move an edge
    short = Pulse(amplitude_w=1.0, width_s=0.2, start_s=0.1)
    assert short.added_w(0.1 + 0.2) == 0.0
    assert short.added_w(0.7 - 0.4) == 0.0
    assert Pulse(amplitude_w=1.0, width_s=0.2, start_s=0.3).added_w(0.7 - 0.4) == 1.0


@pytest.mark.parametrize("dt_s", GRIDS_S)
def test_pulse_train_matches_integer_reference_on_grid(dt_s):
    k0, kp, kw, count, amp = 3, 20, 7, 4, 0.3
    train = PulseTrain(amplitude_w=amp, period_s=kp * dt_s, count=count, width_s=kw * dt_s, start_s=k0 * dt_s)
    k, t = grid(dt_s, 150)
    got = np.array([train.added_w(float(x)) for x in t])
    rel = k - k0
    expected = amp * ((rel >= 0) & (rel < count * kp) & (np.mod(rel, kp) < kw))
    np.testing.assert_array_equal(got, expected)
    assert np.count_nonzero(got) == count * kw


def test_pulse_train_duty_gives_width():
    train = PulseTrain(amplitude_w=0.1, period_s=100.0, count=3, duty=0.25)
    assert train.width_s == pytest.approx(25.0, abs=1e-12)
    assert train.added_w(24.999) == 0.1 and train.added_w(25.0) == 0.0
    assert train.added_w(200.0) == 0.1 and train.added_w(300.0) == 0.0  # only 3 pulses
    assert train.end_s == pytest.approx(225.0, abs=1e-9)


@pytest.mark.parametrize("dt_s", GRIDS_S)
def test_ramp_matches_linear_reference_on_grid(dt_s):
    k0, kd = 10, 50
    ramp = Ramp(from_w=0.1, to_w=0.4, duration_s=kd * dt_s, start_s=k0 * dt_s)
    k, t = grid(dt_s, 100)
    got = np.array([ramp.added_w(float(x)) for x in t])
    expected = 0.1 + 0.3 * np.clip((k - k0) / kd, 0.0, 1.0)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert ramp.added_w(-1.0) == 0.0  # nothing before the profile starts


def test_ramp_next_change_is_the_next_sample_while_running():
    ramp = Ramp(from_w=0.0, to_w=0.3, duration_s=10.0, start_s=5.0)
    assert ramp.next_change_s(1.0) == 5.0
    assert ramp.next_change_s(7.5) == 7.5
    assert ramp.next_change_s(15.0) is None


@pytest.mark.parametrize("dt_s", GRIDS_S)
def test_schedule_steps_land_on_their_sample(dt_s):
    steps = (ScheduleStep(5 * dt_s, "IDLE", 0.05), ScheduleStep(25 * dt_s, "IMAGING", 0.5),
             ScheduleStep(60 * dt_s, "IDLE", 0.05))
    sched = Schedule(steps)
    k, t = grid(dt_s, 80)
    got = np.array([sched.added_w(float(x)) for x in t])
    expected = np.select([k >= 60, k >= 25, k >= 5], [0.05, 0.5, 0.05], 0.0)
    np.testing.assert_array_equal(got, expected)
    modes = [sched.mode_at(float(x)) for x in t]
    assert modes[4] is None and modes[5] == "IDLE" and modes[25] == "IMAGING" and modes[79] == "IDLE"


def test_schedule_next_change_skips_steps_with_equal_power():
    sched = Schedule((ScheduleStep(0.0, "A", 0.1), ScheduleStep(10.0, "B", 0.1), ScheduleStep(20.0, "C", 0.2)))
    assert sched.next_change_s(0.0) == 20.0
    assert sched.next_change_s(20.0) is None


PROFILES = (
    Pulse(amplitude_w=0.33, width_s=45.0, start_s=12.3),
    PulseTrain(amplitude_w=0.2, period_s=7.0, count=5, width_s=2.5, start_s=1.0),
    Ramp(from_w=0.2, to_w=0.0, duration_s=9.0, start_s=3.0),
    Schedule((ScheduleStep(2.0, "IMAGING", 0.5), ScheduleStep(9.5, "IDLE", 0.05))),
    ConstantLoad(0.05),
)


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.TYPE)
def test_next_change_predicts_the_first_differing_sample(profile):
    """On a fine grid, the output is constant strictly before next_change_s and differs at it (edges)."""
    dt_ns = 10_000_000  # 10 ms
    t = [i * dt_ns / 1e9 for i in range(-200, 8000)]
    values = [profile.added_w(x) for x in t]
    first_diff = [None] * len(t)  # index of the first later sample whose value differs
    for i in range(len(t) - 2, -1, -1):
        first_diff[i] = i + 1 if values[i + 1] != values[i] else first_diff[i + 1]
    for i, x in enumerate(t[:-1]):
        nxt, j = profile.next_change_s(x), first_diff[i]
        if nxt is None:
            assert j is None, f"t={x}: None but output changes at {t[j]}"
        elif nxt == x:
            assert j == i + 1  # ramp: the next sample differs
        else:
            assert j is not None, f"t={x}: predicted change at {nxt} but none follows"
            edge = t[j] == pytest.approx(nxt, abs=1e-12)  # the value at nxt already differs
            ramp_start = isinstance(profile, Ramp) and t[j - 1] == pytest.approx(nxt, abs=1e-12)
            assert edge or ramp_start, f"t={x}: predicted {nxt}, first differing sample {t[j]}"


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.TYPE)
def test_dict_round_trip(profile):
    assert profile_from_dict(profile_to_dict(profile)) == profile


BAD_NUMBERS = st.one_of(
    st.just(math.nan), st.just(math.inf), st.just(-math.inf),
    st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False),
)


@given(bad=BAD_NUMBERS, field=st.sampled_from(["amplitude_w", "width_s", "start_s"]))
def test_pulse_refuses_bad_values_naming_the_field(bad, field):
    kwargs = {"amplitude_w": 0.1, "width_s": 45.0, "start_s": 0.0, field: bad}
    with pytest.raises(RangeError, match=f"pulse.{field}"):
        Pulse(**kwargs)


@given(bad=BAD_NUMBERS, field=st.sampled_from(["amplitude_w", "period_s", "width_s", "start_s"]))
def test_pulse_train_refuses_bad_values(bad, field):
    kwargs = {"amplitude_w": 0.1, "period_s": 10.0, "count": 2, "width_s": 4.0, "start_s": 0.0, field: bad}
    with pytest.raises(RangeError, match="pulse_train"):
        PulseTrain(**kwargs)


def test_pulse_train_structural_errors():
    with pytest.raises(ConfigError, match="exactly one of width_s or duty"):
        PulseTrain(amplitude_w=0.1, period_s=10.0, count=2, width_s=2.0, duty=0.2)
    with pytest.raises(RangeError, match="below period_s"):
        PulseTrain(amplitude_w=0.1, period_s=10.0, count=2, width_s=10.0)
    with pytest.raises(RangeError, match="count"):
        PulseTrain(amplitude_w=0.1, period_s=10.0, count=0, width_s=2.0)
    with pytest.raises(ConfigError, match="count"):
        PulseTrain(amplitude_w=0.1, period_s=10.0, count=2.5, width_s=2.0)


def test_schedule_refuses_unordered_and_bad_steps():
    with pytest.raises(RangeError, match=r"steps\[1\].at_s"):
        Schedule((ScheduleStep(10.0, "A", 0.1), ScheduleStep(10.0, "B", 0.2)))
    with pytest.raises(RangeError, match="power_w"):
        ScheduleStep(0.0, "A", -0.1)
    with pytest.raises(ConfigError, match="mode"):
        ScheduleStep(0.0, "", 0.1)
    with pytest.raises(ConfigError, match="at least one step"):
        Schedule(())


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"type": "pulse", "amplitude_w": 0.1}, "missing key.*width_s"),
        ({"type": "pulse", "amplitude_w": 0.1, "width_s": 1.0, "widht_s": 2.0}, "unknown key.*widht_s"),
        ({"type": "sawtooth"}, "type"),
        ({"amplitude_w": 0.1}, "type"),
        ({"type": "schedule", "steps": [{"at_s": 0, "mode": "A"}]}, r"steps\[0\].*missing.*power_w"),
        ({"type": "schedule", "steps": [{"at_s": 0, "mode": "A", "power_w": 1, "x": 1}]}, r"unknown key.*x"),
        ({"type": "schedule", "steps": {"at_s": 0}}, "steps: expected a list"),
        ({"type": "ramp", "from_w": "0.1", "to_w": 0.2, "duration_s": 1}, "from_w: expected a number"),
        ({"type": "constant", "power_w": 0.1, "description": 3}, "description"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_profile_from_dict_is_strict(data, match):
    with pytest.raises(ConfigError, match=match):
        profile_from_dict(data, where="x.yaml")
