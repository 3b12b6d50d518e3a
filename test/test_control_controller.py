"""CryoController: sign convention, modes, bumpless switches, filter initialisation, clamping, stale handling."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cryocooler_ros.control.controller import CryoController
from cryocooler_ros.control.params import ControllerConfig
from cryocooler_ros.errors import RangeError

LIMITS = (0.5, 2.0)


def make(**overrides):
    base = dict(drive__current_min_a=LIMITS[0], drive__current_max_a=LIMITS[1], stale__reduced_current_a=0.6,
                startup__current_a=LIMITS[0])
    base.update(overrides)
    return CryoController(ControllerConfig.from_params(None, **base))


def settle_open_loop(ctl, current_a, y_k=150.0, n=3):
    ctl.set_open_loop(current_a)
    for _ in range(n):
        ctl.update(y_k)


def test_warmer_tip_more_current():
    ctl = make(structure="1dof", gains__ki=0.0)
    settle_open_loop(ctl, 1.2)
    ctl.set_closed_loop(150.0)
    base = ctl.update(150.0)
    warm = ctl.update(151.0)
    assert warm > base  # more current, colder tip
    assert ctl.state()["error_k"] == pytest.approx(-1.0)


def test_modes_off_open_loop():
    ctl = make()
    assert ctl.update(150.0) == LIMITS[0]  # off: zero current, clamped to the drive minimum
    ctl.set_open_loop(1.5)
    assert ctl.update(150.0) == 1.5
    with pytest.raises(RangeError, match="drive limits"):
        ctl.set_open_loop(5.0)
    assert ctl.update(150.0) == 1.5 and ctl.state()["mode"] == "open_loop"


@pytest.mark.parametrize("structure", ["1dof", "2dof"])
def test_entering_closed_loop_is_bumpless_and_filter_starts_at_measurement(structure):
    ctl = make(structure=structure)
    settle_open_loop(ctl, 1.55, y_k=151.0)
    ctl.set_closed_loop(146.0)  # 5 K below the measured temperature
    first = ctl.update(151.0)
    assert first == pytest.approx(1.55, abs=1e-12)  # no step caused by the switch
    st_ = ctl.state()
    if structure == "2dof":
        # y[0] = a*T_measured + (1-a)*x
        assert st_["filtered_setpoint_k"] == pytest.approx(0.98 * 151.0 + 0.02 * 146.0)
    else:
        assert st_["filtered_setpoint_k"] == 146.0
    assert ctl.update(151.0) > first  # then the loop acts (cooler target: more current)


def closed_loop_run(ctl, ys):
    return [ctl.update(y) for y in ys]


def ramp(n, start=151.0, slope=-0.05):
    return [start + slope * i for i in range(n)]


def started(structure, prefix):
    ctl = make(structure=structure)
    settle_open_loop(ctl, 1.55, y_k=151.0)
    ctl.set_closed_loop(146.0)
    closed_loop_run(ctl, prefix)
    return ctl


def naive_bump_a(ctl, new_structure=None, new_kp=None):
    """The output step the switch would cause if the integral were left alone (A)."""
    st_ = ctl.state()
    scale = ctl.config.drive_gain_a_per_unit
    y = st_["measurement_k"]
    ref_old = st_["filtered_setpoint_k"]
    ref_new = st_["setpoint_k"] if new_structure == "1dof" else ref_old
    kp_new = st_["kp"] if new_kp is None else new_kp
    return abs(kp_new * (ref_new - y) - st_["kp"] * (ref_old - y)) * scale


@pytest.mark.parametrize(
    ("structure", "new_structure", "new_kp", "new_ki"),
    [("2dof", "1dof", None, None), ("1dof", "2dof", None, None), ("1dof", None, 15.0, None),
     ("2dof", None, None, 0.6), ("1dof", None, 5.0, 0.0)],
)
def test_switch_is_bumpless(structure, new_structure, new_kp, new_ki):
    prefix = ramp(20)
    ctl = started(structure, prefix)
    unswitched = started(structure, prefix)
    naive = naive_bump_a(ctl, new_structure, new_kp)
    if new_structure:
        ctl.set_structure(new_structure)
    else:
        ctl.set_gains(kp=new_kp, ki=new_ki)
    # next sample with the same measurement: the switched controller continues like the unswitched one
    after, reference = ctl.update(prefix[-1]), unswitched.update(prefix[-1])
    assert not ctl.state()["saturated"]
    assert abs(after - reference) <= 0.05 * naive + 1e-9
    if new_structure == "1dof" or new_kp is not None:
        assert naive > 0.01  # without re-basing the switch would step the current by more than 10 mA


def test_filter_a_change_keeps_filtered_setpoint():
    ctl = started("2dof", ramp(20))
    before = ctl.state()["filtered_setpoint_k"]
    ctl.set_filter_a(0.5)
    assert ctl.state()["filter_a"] == 0.5
    ctl.update(ramp(20)[-1])
    assert ctl.state()["filtered_setpoint_k"] == pytest.approx(0.5 * before + 0.5 * 146.0)


def test_closed_to_open_loop_holds_current():
    ctl = make()
    settle_open_loop(ctl, 1.55, y_k=151.0)
    ctl.set_closed_loop(146.0)
    closed_loop_run(ctl, ramp(10))
    held = ctl.current_a
    ctl.set_open_loop()
    assert ctl.update(150.0) == held


def test_stale_hold_and_reduce_and_recovery():
    for action, expected in (("hold", None), ("reduce", 0.6)):
        ctl = make(stale__periods=3, stale__action=action)
        settle_open_loop(ctl, 1.55, y_k=151.0)
        ctl.set_closed_loop(146.0)
        closed_loop_run(ctl, ramp(10))
        last = ctl.current_a
        integral = ctl.state()["i_term"]
        outs, stale = [], []
        for bad in (math.nan, None, 1e6):
            outs.append(ctl.update(bad))
            stale.append(ctl.state()["stale"])
        assert outs[0] == last and outs[1] == last and stale == [False, False, True]
        assert ctl.state()["stale"] and ctl.state()["missed_samples"] == 3
        assert outs[2] == (last if expected is None else expected)
        assert ctl.state()["i_term"] == integral  # invalid samples never reach the integrator
        recovered = ctl.update(151.0 - 0.5)
        assert not ctl.state()["stale"]
        assert abs(recovered - outs[2]) < 0.02  # bumpless resumption from the safe output


def test_stale_not_raised_before_n_periods():
    ctl = make(stale__periods=4)
    ctl.set_open_loop(1.0)
    for _ in range(3):
        ctl.update(math.inf)
    assert not ctl.state()["stale"]
    ctl.update(math.inf)
    assert ctl.state()["stale"]


def test_bad_commands_change_nothing():
    ctl = make()
    ctl.set_closed_loop(146.0)
    before = ctl.state()
    for bad in (lambda: ctl.set_setpoint(math.nan), lambda: ctl.set_setpoint(1000.0),
                lambda: ctl.set_gains(kp=-1.0), lambda: ctl.set_structure("3dof"), lambda: ctl.set_filter_a(1.5),
                lambda: ctl.set_antiwindup("clamp"), lambda: ctl.update(150.0, dt_s=-1.0)):
        with pytest.raises(RangeError):
            bad()
    assert ctl.state() == before


def test_state_has_telemetry_keys():
    keys = {"error_k", "p_term", "i_term", "filtered_setpoint_k", "setpoint_k", "current_a", "saturated",
            "antiwindup_active", "stale", "mode", "structure", "kp", "ki", "filter_a"}
    ctl = make()
    ctl.set_closed_loop(146.0)
    ctl.update(150.0)
    st_ = ctl.state()
    assert keys <= set(st_)
    assert st_["p_term"] + st_["i_term"] == pytest.approx(st_["current_a"])


def test_antiwindup_reported_when_saturated():
    ctl = make(structure="1dof", gains__kp=100.0)
    settle_open_loop(ctl, 1.0, y_k=151.0)
    ctl.set_closed_loop(100.0)
    outs = [ctl.update(151.0) for _ in range(20)]
    assert outs[0] == pytest.approx(1.0)  # bumpless entry, then the integral drives it into the limit
    assert outs[-1] == LIMITS[1]
    st_ = ctl.state()
    assert st_["saturated"] and st_["antiwindup_active"]


samples = st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6))


@settings(max_examples=200, deadline=None)
@given(
    ys=st.lists(samples, min_size=1, max_size=40),
    setpoint=st.floats(40.0, 300.0),
    kp=st.floats(0.0, 1000.0),
    ki=st.floats(0.0, 1000.0),
    structure=st.sampled_from(["1dof", "2dof"]),
    strategy=st.sampled_from(["none", "back_calculation", "conditional"]),
)
def test_current_always_within_limits(ys, setpoint, kp, ki, structure, strategy):
    ctl = make(structure=structure, gains__kp=kp, gains__ki=ki, antiwindup__strategy=strategy)
    ctl.set_open_loop(1.0)
    ctl.update(150.0)
    ctl.set_closed_loop(setpoint)
    for y in ys:
        try:
            out = ctl.update(y)
        except RangeError:
            out = ctl.current_a  # an overflowing PI refuses the sample; the last command stands
        assert LIMITS[0] <= out <= LIMITS[1]
        assert LIMITS[0] <= ctl.state()["current_a"] <= LIMITS[1]
