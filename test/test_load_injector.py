"""LoadInjectorCore: output sample by sample in simulated time, requests, refusals that change nothing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.load import (
    LOAD_PARAMS,
    TRIGGERED_PULSE,
    LoadInjectorCore,
    Pulse,
    Ramp,
    Schedule,
    ScheduleStep,
    load_load_params,
)
from cryocooler_ros.paramspec import defaults

REPO = Path(__file__).resolve().parent.parent
DT_NS = 100_000_000  # 0.1 s, the shipped publish period
BASE_W = 0.02
PARAMS = {**defaults(LOAD_PARAMS), "load.base_load_w": BASE_W, "load.max_load_w": 1.0, "load.max_width_s": 600.0}


@pytest.fixture(autouse=True)
def _share_dir(monkeypatch):
    monkeypatch.setenv("CRYOCOOLER_SHARE_DIR", str(REPO))


def make_core() -> LoadInjectorCore:
    profiles = {
        "p45": Pulse(amplitude_w=0.1188, width_s=45.0, start_s=0.0),
        "sched": Schedule((ScheduleStep(0.0, "IMAGING", 0.5), ScheduleStep(600.0, "IDLE", 0.05))),
        "ramp": Ramp(from_w=0.0, to_w=0.3, duration_s=10.0),
    }
    return LoadInjectorCore(PARAMS, profiles)


def sample_times(n: int) -> list[float]:
    """Simulated time as a node sees it: whole nanoseconds converted to seconds."""
    return [k * DT_NS / 1e9 for k in range(n)]


def outputs(core: LoadInjectorCore, times) -> np.ndarray:
    return np.array([core.load_w(t) for t in times])


def test_started_pulse_matches_profile_sample_by_sample():
    core = make_core()
    core.start_profile("p45", 12.3)
    k = np.arange(1000)
    got = outputs(core, sample_times(1000))
    expected = BASE_W + 0.1188 * ((k >= 123) & (k < 123 + 450))
    np.testing.assert_array_equal(got, expected)
    assert core.state(12.3)["next_change_s"] == pytest.approx(57.3, abs=1e-12)


def test_schedule_with_mode_and_state():
    core = make_core()
    core.start_profile("sched", 100.0)
    st0 = core.state(99.9)
    assert st0["load_w"] == BASE_W and st0["detector_mode"] is None and st0["next_change_s"] == 100.0
    st1 = core.state(100.0)
    assert st1["load_w"] == pytest.approx(BASE_W + 0.5, abs=1e-15) and st1["detector_mode"] == "IMAGING"
    assert st1["next_change_s"] == 700.0 and not st1["finished"]
    st2 = core.state(700.0)
    assert st2["load_w"] == pytest.approx(BASE_W + 0.05, abs=1e-15) and st2["detector_mode"] == "IDLE"
    assert st2["next_change_s"] is None and st2["finished"]
    assert st2["active_profile"] == "sched" and st2["base_load_w"] == BASE_W and st2["profile_start_s"] == 100.0


def test_trigger_pulse_and_stop():
    core = make_core()
    core.trigger_pulse(0.5, 60.0, 30.0)
    k = np.arange(1200)
    got = outputs(core, sample_times(1200))
    np.testing.assert_array_equal(got, BASE_W + 0.5 * ((k >= 300) & (k < 900)))
    assert core.state(31.0)["active_profile"] == TRIGGERED_PULSE
    core.stop(50.0)
    assert core.load_w(50.0) == BASE_W
    assert core.state(50.0) == {
        "active_profile": "", "load_w": BASE_W, "next_change_s": None, "base_load_w": BASE_W,
        "profile_start_s": None, "finished": False, "detector_mode": None,
    }


def test_a_new_request_replaces_the_active_profile():
    core = make_core()
    core.start_profile("sched", 0.0)
    core.trigger_pulse(0.2, 5.0, 10.0)
    assert core.load_w(9.9) == BASE_W  # the replaced schedule no longer counts
    assert core.load_w(10.0) == pytest.approx(BASE_W + 0.2, abs=1e-15)
    assert core.load_w(15.0) == BASE_W


def test_ramp_next_change_is_now_while_running():
    core = make_core()
    core.start_profile("ramp", 5.0)
    assert core.next_change_s(7.0) == 7.0
    assert core.load_w(10.0) == pytest.approx(BASE_W + 0.15, abs=1e-12)
    assert core.next_change_s(15.0) is None


def snapshot(core: LoadInjectorCore) -> list:
    times = [*sample_times(50), 12.3, 57.3, 99.9, 100.0, 700.0, 1e4]
    return [core.state(t) for t in times]


BAD_NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf]), st.floats(max_value=-1e-9, allow_nan=False),
)


@settings(max_examples=60, deadline=None)
@given(
    amplitude=st.one_of(BAD_NUMBERS, st.floats(min_value=1.0 - BASE_W + 1e-9, max_value=1e6)),
    width=st.floats(min_value=1e-3, max_value=600.0),
)
def test_trigger_pulse_refuses_bad_or_excessive_amplitude_and_changes_nothing(amplitude, width):
    core = make_core()
    core.start_profile("p45", 12.3)
    before = snapshot(core)
    with pytest.raises(RangeError, match=r"amplitude|max_load_w"):
        core.trigger_pulse(amplitude, width, 20.0)
    assert snapshot(core) == before


@settings(max_examples=60, deadline=None)
@given(width=st.one_of(BAD_NUMBERS, st.just(0.0), st.floats(min_value=600.0 + 1e-6, max_value=1e9)))
def test_trigger_pulse_refuses_bad_or_excessive_width_and_changes_nothing(width):
    core = make_core()
    core.start_profile("sched", 100.0)
    before = snapshot(core)
    with pytest.raises(RangeError, match="width"):
        core.trigger_pulse(0.1, width, 20.0)
    assert snapshot(core) == before


@settings(max_examples=40, deadline=None)
@given(t=BAD_NUMBERS, request=st.sampled_from(["start", "pulse", "stop"]))
def test_requests_refuse_bad_times_and_change_nothing(t, request):
    core = make_core()
    core.start_profile("p45", 12.3)
    before = snapshot(core)
    call = {"start": lambda: core.start_profile("sched", t), "pulse": lambda: core.trigger_pulse(0.1, 1.0, t),
            "stop": lambda: core.stop(t)}[request]
    with pytest.raises(RangeError, match="t_s"):
        call()
    assert snapshot(core) == before


@pytest.mark.parametrize("name", ["nope", "", None, 3])
def test_unknown_profile_refused_naming_known_ones(name):
    core = make_core()
    core.start_profile("p45", 12.3)
    before = snapshot(core)
    with pytest.raises(ConfigError, match="unknown; known: p45, ramp, sched"):
        core.start_profile(name, 1.0)
    assert snapshot(core) == before


@pytest.mark.parametrize("base_w", [math.nan, -0.1, 0.6, 20.0])
def test_set_base_load_refused_when_bad_or_over_the_limit_with_active_profile(base_w):
    core = make_core()
    core.start_profile("sched", 0.0)  # peak 0.5 W: base above 0.5 W exceeds 1.0 W
    before = snapshot(core)
    with pytest.raises(RangeError):
        core.set_base_load(base_w)
    assert snapshot(core) == before


def test_set_base_load_applies():
    core = make_core()
    core.set_base_load(0.1)
    assert core.load_w(0.0) == 0.1 and core.state(0.0)["base_load_w"] == 0.1


def test_profiles_over_the_limits_refused_at_load():
    with pytest.raises(RangeError, match="max_load_w"):
        LoadInjectorCore(PARAMS, {"big": Pulse(amplitude_w=0.99, width_s=1.0)})
    with pytest.raises(RangeError, match="max_width_s"):
        LoadInjectorCore(PARAMS, {"long": Pulse(amplitude_w=0.1, width_s=601.0)})
    with pytest.raises(ConfigError, match=r"profiles\.default"):
        LoadInjectorCore({**PARAMS, "profiles.default": "nope"}, {})
    with pytest.raises(ConfigError, match="not a valid profile name"):
        LoadInjectorCore(PARAMS, {"Bad Name": Pulse(amplitude_w=0.1, width_s=1.0)})


def test_default_profile_starts_at_construction():
    core = LoadInjectorCore({**PARAMS, "profiles.default": "p"}, {"p": Pulse(amplitude_w=0.1, width_s=2.0)}, 5.0)
    assert core.state(5.0)["active_profile"] == "p" and core.load_w(6.9) == pytest.approx(BASE_W + 0.1)
    assert core.load_w(7.0) == BASE_W


def test_shipped_config_and_profiles_load():
    params = load_load_params()
    assert set(params) == {s.name for s in LOAD_PARAMS}
    core = LoadInjectorCore.from_config()
    for name in ("table2_pulse_118p8mw", "table2_pulse_220p5mw", "table2_pulse_330mw", "table3_disturbance_0p5w",
                 "pulse_train_example", "detector_schedule_example"):
        assert name in core.profile_names
    for name, amp in (("table2_pulse_118p8mw", 0.1188), ("table2_pulse_220p5mw", 0.2205),
                      ("table2_pulse_330mw", 0.330)):
        p = core.profile(name)
        assert isinstance(p, Pulse) and p.amplitude_w == amp and p.width_s == 45.0
    assert core.profile("table3_disturbance_0p5w").peak_w == 0.5
