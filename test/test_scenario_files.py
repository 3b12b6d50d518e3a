"""Scenario files: every shipped one loads; each class of invalid file is refused naming the key."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.load import LOAD_PARAMS, LoadInjectorCore, Pulse, Schedule
from cryocooler_ros.paramspec import ParamSpec, defaults
from cryocooler_ros.scenario import (
    DEFAULT_CSV_CHANNELS,
    Scenario,
    check_overrides,
    load_scenario,
    parse_scenario,
    scenario_path,
    shipped_scenarios,
)

REPO = Path(__file__).resolve().parent.parent
EXPECTED = {
    "default", "fig7_cooldown", "fig8_current_step_1p55_1p69", "fig9_current_step_1p69_1p83",
    "fig10_current_step_1p55_1p48", "fig11_load_pulse_118p8mw", "fig12_load_pulse_220p5mw",
    "fig13_load_pulse_330mw", "fig14_1dof_kp7p5", "fig15_1dof_kp15", "fig16_2dof_kp10",
}

MINIMAL = {
    "name": "t",
    "duration_s": 100.0,
    "initial_state": {"cold_tip_k": 150.0, "mode": "OFF"},
}
FULL = {
    **MINIMAL,
    "description": "d",
    "time_mode": "real",
    "tc_script": [{"at_s": 0, "tc": "mode", "value": "OPEN_LOOP"}],
    "load": [{"at_s": 10, "profile": "table2_pulse_118p8mw"},
             {"at_s": 50, "inline": {"type": "pulse", "amplitude_w": 0.2, "width_s": 5}}],
    "plant": {"parameters": {"cold_tip.heat_capacity_j_per_k": 3.5}, "sensor_noise": False, "seed": 7},
    "controller": {"parameters": {"gains.kp": 7.5}},
    "record": {"topics": ["/cold_tip_k", "diagnostics"], "csv_channels": ["cold_tip_k"], "plots": False},
}


@pytest.fixture(autouse=True)
def _share_dir(monkeypatch):
    monkeypatch.setenv("CRYOCOOLER_SHARE_DIR", str(REPO))


def write(tmp_path: Path, data, name="s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_every_shipped_scenario_loads_and_its_loads_fit_the_injector():
    paths = shipped_scenarios()
    assert {p.stem for p in paths} >= EXPECTED
    injector_limits = LoadInjectorCore.from_config()
    for path in paths:
        sc = load_scenario(path)
        assert isinstance(sc, Scenario) and sc.name == path.stem, path
        assert sc.description and sc.time_mode == "sim"
        for ev in sc.load:
            assert ev.at_s < sc.duration_s
            assert ev.profile.peak_w + injector_limits.base_load_w <= injector_limits.max_load_w
        steps = sc.tc_script_data()
        assert all(0 <= s["at_s"] < sc.duration_s for s in steps), path


def test_shipped_paper_loads_are_the_papers():
    for name, amp in (("fig11_load_pulse_118p8mw", 0.1188), ("fig12_load_pulse_220p5mw", 0.2205),
                      ("fig13_load_pulse_330mw", 0.330)):
        (ev,) = load_scenario(scenario_path(name)).load
        assert isinstance(ev.profile, Pulse) and ev.profile.amplitude_w == amp and ev.profile.width_s == 45.0
    for name, kp, structure in (("fig14_1dof_kp7p5", 7.5, "1dof"), ("fig15_1dof_kp15", 15.0, "1dof"),
                                ("fig16_2dof_kp10", 10.0, "2dof")):
        sc = load_scenario(scenario_path(name))
        tcs = {s["tc"]: s["value"] for s in sc.tc_script_data() if s["at_s"] == 0}
        assert tcs["kp"] == kp and tcs["ki"] == 0.3 and tcs["controller"] == structure
        assert [e.profile.peak_w for e in sc.load] == [0.5]
    for name, before, after in (("fig8_current_step_1p55_1p69", 1.55, 1.69), ("fig9_current_step_1p69_1p83", 1.69,
                                1.83), ("fig10_current_step_1p55_1p48", 1.55, 1.48)):
        currents = [s["value"] for s in load_scenario(scenario_path(name)).tc_script_data()
                    if s["tc"] == "open_loop_current_a"]
        assert currents == [before, after]


def test_minimal_scenario_gets_documented_defaults():
    sc = parse_scenario(MINIMAL)
    assert sc.time_mode == "sim" and sc.tc_script == () and sc.load == () and sc.description == ""
    assert sc.plant.parameters == {} and sc.plant.sensor_noise is None and sc.plant.seed is None
    assert sc.record.topics is None and sc.record.csv_channels == DEFAULT_CSV_CHANNELS and sc.record.plots


def test_full_scenario_parses_every_section(tmp_path):
    sc = load_scenario(write(tmp_path, FULL))
    assert sc.time_mode == "real" and sc.initial_state.cold_tip_k == 150.0
    assert [e.name for e in sc.load] == ["table2_pulse_118p8mw", "t_load1"]
    assert [e.inline for e in sc.load] == [False, True]
    assert sc.plant.parameters["cold_tip.heat_capacity_j_per_k"] == 3.5 and sc.plant.seed == 7
    assert sc.controller_overrides == {"gains.kp": 7.5}
    assert sc.record.topics == ("/cold_tip_k", "diagnostics") and not sc.record.plots
    steps = sc.tc_script_data()
    steps[0]["value"] = "changed"  # a copy: the scenario stays as loaded
    assert sc.tc_script_data()[0]["value"] == "OPEN_LOOP"
    assert set(sc.load_profiles()) == {"table2_pulse_118p8mw", "t_load1"}


def test_load_shorthand_and_schedule_inline():
    sc = parse_scenario({**MINIMAL, "load": "detector_schedule_example"})
    assert sc.load[0].at_s == 0.0 and isinstance(sc.load[0].profile, Schedule)


def test_tc_script_file_resolved_next_to_the_scenario(tmp_path):
    (tmp_path / "tcs.yaml").write_text("- {at_s: 0, tc: noop}\n")
    sc = load_scenario(write(tmp_path, {**MINIMAL, "tc_script": "tcs.yaml"}))
    assert sc.tc_script == tmp_path / "tcs.yaml" and sc.tc_script_data() == tmp_path / "tcs.yaml"


def mutate(path: str, value):
    """FULL with the dotted ``path`` set to ``value`` (``...`` deletes it)."""
    data = copy.deepcopy(FULL)
    *parents, last = path.split("/")
    node = data
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    if value is ...:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


INVALID = [
    # (mutation path, value, error class, text the message must contain)
    ("name", ..., ConfigError, "missing key(s) name"),
    ("duration_s", ..., ConfigError, "missing key(s) duration_s"),
    ("initial_state", ..., ConfigError, "missing key(s) initial_state"),
    ("extra_key", 1, ConfigError, "unknown key(s) extra_key"),
    ("name", "Bad Name", ConfigError, "name:"),
    ("description", 5, ConfigError, "description"),
    ("duration_s", -1.0, RangeError, "duration_s"),
    ("duration_s", math.nan, RangeError, "duration_s"),
    ("duration_s", "long", ConfigError, "duration_s"),
    ("time_mode", "fast", RangeError, "time_mode"),
    ("initial_state/cold_tip_k", ..., ConfigError, "initial_state.cold_tip_k"),
    ("initial_state/cold_tip_k", math.inf, RangeError, "initial_state.cold_tip_k"),
    ("initial_state/cold_tip_k", 1000.0, RangeError, "initial_state.cold_tip_k"),
    ("initial_state/mode", "SAFE", RangeError, "initial_state.mode"),
    ("initial_state/velocity", 1, ConfigError, "initial_state.velocity"),
    ("initial_state", [1], ConfigError, "initial_state: expected a mapping"),
    ("tc_script", {"at_s": 0}, ConfigError, "tc_script"),
    ("tc_script/0", "mode OFF", ConfigError, "tc_script[0]"),
    ("tc_script", "missing_file.yaml", ConfigError, "tc_script: file"),
    ("load", 5, ConfigError, "load:"),
    ("load/0/at_s", ..., ConfigError, "load[0].at_s"),
    ("load/0/at_s", 1e9, RangeError, "load[0].at_s"),
    ("load/1/at_s", 5.0, RangeError, "load[1].at_s"),
    ("load/0/profile", "no_such_profile", ConfigError, "load[0].profile"),
    ("load/0/inline", {"type": "constant", "power_w": 0.1}, ConfigError, "load[0]: give exactly one"),
    ("load/0/when", 1, ConfigError, "load[0].when"),
    ("load/1/inline", {"type": "pulse", "amplitude_w": 0.2}, ConfigError, "load[1].inline"),
    ("load/1/inline", {"type": "pulse", "amplitude_w": -0.2, "width_s": 1}, RangeError, "load[1].inline"),
    ("plant/parameters", {"Not Dotted": 1}, ConfigError, "plant.parameters"),
    ("plant/parameters", {"a.b": math.nan}, RangeError, "plant.parameters.a.b"),
    ("plant/parameters", {"a.b": {"c": 1}}, ConfigError, "plant.parameters.a.b"),
    ("plant/sensor_noise", "yes", ConfigError, "plant.sensor_noise"),
    ("plant/seed", -3, RangeError, "plant.seed"),
    ("plant/seed", 1.5, ConfigError, "plant.seed"),
    ("plant/noise", True, ConfigError, "plant.noise"),
    ("controller/gains", {}, ConfigError, "controller.gains"),
    ("controller/parameters", {"gains.kp": [1, "x"]}, ConfigError, "controller.parameters.gains.kp"),
    ("record/topics", "some", ConfigError, "record.topics"),
    ("record/topics", ["bad topic"], ConfigError, "record.topics[0]"),
    ("record/csv_channels", ["cold_tip_k", "cold_tip_k"], ConfigError, "record.csv_channels"),
    ("record/csv_channels", [3], ConfigError, "record.csv_channels[0]"),
    ("record/plots", 1, ConfigError, "record.plots"),
    ("record/format", "csv", ConfigError, "record.format"),
]


@pytest.mark.parametrize(("path", "value", "error", "text"), INVALID, ids=[f"{p}={v!r}" for p, v, *_ in INVALID])
def test_invalid_scenario_refused_naming_the_key(tmp_path, path, value, error, text):
    file = write(tmp_path, mutate(path, value))
    with pytest.raises(error) as info:
        load_scenario(file)
    assert text in str(info.value) and str(file) in str(info.value)


def test_non_mapping_and_bad_yaml_refused(tmp_path):
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_scenario(write(tmp_path, [1, 2]))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_scenario(bad)


def test_check_overrides_against_specs():
    specs = (ParamSpec("gains.kp", "float", 10.0, "kp", "", 0.0, 100.0), ParamSpec("x", "int", 1, "x"))
    assert check_overrides({"gains.kp": 7}, specs, "controller") == {"gains.kp": 7.0}
    with pytest.raises(ConfigError, match=r"unknown parameter.*gains\.kq"):
        check_overrides({"gains.kq": 7}, specs, "controller")
    with pytest.raises(RangeError, match=r"gains\.kp"):
        check_overrides({"gains.kp": 700}, specs, "controller")


def test_inline_load_registers_with_injector():
    sc = parse_scenario(FULL)
    core = LoadInjectorCore(defaults(LOAD_PARAMS), {})
    for name, profile in sc.load_profiles().items():
        core.add_profile(name, profile)
    core.start_profile("t_load1", 50.0)
    assert core.load_w(54.9) == pytest.approx(0.2, abs=1e-15) and core.load_w(55.0) == 0.0


@pytest.mark.parametrize(("plant", "frozen_enabled"), [
    ({"sensor_noise": False}, False),
    ({"parameters": {"sensor.noise_enabled": False}}, False),
    ({"sensor_noise": True}, None),
    ({}, None),
])
def test_a_noise_free_scenario_switches_the_frozen_check_off(tmp_path, plant, frozen_enabled):
    """The frozen-reading check presumes readout noise; the runner turns it off for a noise-free plant (a settled,
    quantised, noise-free reading repeats exactly and would trip it)."""
    from cryocooler_ros.runner import _overrides

    sc = parse_scenario({"name": "quiet", "duration_s": 60.0, "initial_state": {"cold_tip_k": 145.0, "mode": "OFF"},
                         "plant": plant})
    data = yaml.safe_load(_overrides(sc, tmp_path, lockstep=True).read_text())
    assert data["tctm_gateway"]["ros__parameters"].get("health.frozen.enabled") is frozen_enabled
