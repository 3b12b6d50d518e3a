"""The TC/TM/event dictionary: strict loading, the shipped file, its agreement with the gateway parameters."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from cryocooler_ros.errors import ConfigError
from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import MODES, load_dictionary, markdown_table, parse_dictionary
from cryocooler_ros.tctm.params import GATEWAY_PARAMS, load_gateway_params

REPO = Path(__file__).resolve().parents[1]
DICT_PATH = REPO / "config" / "tctm_dictionary.yaml"
RAW = yaml.safe_load(DICT_PATH.read_text())
D = load_dictionary(DICT_PATH)

REQUIRED_TCS = ("mode", "setpoint_k", "standby_setpoint_k", "controller", "kp", "ki", "filter_a",
                "open_loop_current_a", "noop", "reset_counters", "clear_safe")
REQUIRED_TM = ("sequence", "mode", "cold_tip_k", "setpoint_k", "filtered_setpoint_k", "current_a", "load_w",
               "controller", "kp", "ki", "tc_accepted", "tc_rejected", "health", "safe", "time_in_band_s")


def test_shipped_dictionary_has_required_names():
    for name in REQUIRED_TCS:
        assert name in D.telecommands, name
    for name in REQUIRED_TM:
        assert name in D.telemetry, name
    assert D.tc("mode").choices == ("OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP")
    assert D.tc("controller").choices == ("1dof", "2dof")


def test_ranges_agree_with_controller_limits():
    from cryocooler_ros.config import config_path, load_node_params
    from cryocooler_ros.control.params import CONTROLLER_PARAMS

    ctl = load_node_params(config_path("controller.yaml"), "controller", CONTROLLER_PARAMS)
    drive = (ctl["drive.current_min_a"], ctl["drive.current_max_a"])
    assert (D.tc("open_loop_current_a").min, D.tc("open_loop_current_a").max) == drive  # accepted => takes effect
    assert (D.tc("kp").min, D.tc("kp").max) == (0.0, 100.0)
    assert (D.tc("ki").min, D.tc("ki").max) == (0.0, 10.0)
    fa = D.tc("filter_a")
    assert (fa.min, fa.max, fa.min_exclusive, fa.max_exclusive) == (0.0, 1.0, False, True)


def test_default_path_uses_share_dir(monkeypatch):
    monkeypatch.setenv("CRYOCOOLER_SHARE_DIR", str(REPO))
    assert load_dictionary() == D
    assert load_gateway_params() == defaults(GATEWAY_PARAMS)


def test_gateway_params_match_dictionary():
    """Every valued TC has an initial-value parameter of the same name, unit, kind and range."""
    specs = {s.name: s for s in GATEWAY_PARAMS}
    for tc in D.telecommands.values():
        if not tc.valued or tc.name == "mode":
            continue
        spec = specs[tc.name]
        if tc.kind == "float":
            assert (spec.kind, spec.min, spec.max, spec.unit) == ("float", tc.min, tc.max, tc.unit), tc.name
        else:
            assert (spec.kind, spec.choices) == ("str", tc.choices), tc.name


def test_markdown_table_lists_everything():
    table = markdown_table(D)
    for name in [*D.telecommands, *D.telemetry, *D.events]:
        assert f"`{name}`" in table
    assert "[0, 1)" in table


def test_docs_tables_are_current():
    """docs/tctm.md embeds the generated tables verbatim."""
    doc = (REPO / "docs" / "tctm.md").read_text()
    assert markdown_table(D) in doc


def test_event_render_checks_fields():
    ev = D.event("MODE_CHANGED")
    assert ev.render({"old": "OFF", "new": "COOLDOWN", "cause": "TC"}) == "mode OFF -> COOLDOWN (TC)"
    with pytest.raises(ConfigError, match="MODE_CHANGED"):
        ev.render({"old": "OFF"})


def test_limit_state():
    ch = D.telemetry["current_a"]
    assert [ch.limit_state(v) for v in (1.0, 2.45, 2.6, None, float("nan"))] == ["OK", "WARN", "ERROR", "OK", "OK"]


def test_limited_channels_are_those_with_a_limit():
    assert sorted(name for name, ch in D.telemetry.items() if ch.limited) == ["cold_tip_k", "current_a"]
    data = copy.deepcopy(RAW)
    entry = next(e for e in data["telemetry"] if e["name"] == "power_w")
    entry["warn_low"] = 0.5
    assert parse_dictionary(data, "dict").telemetry["power_w"].limited


def _mutated(path: list, value=None, delete=False):
    data = copy.deepcopy(RAW)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "delete", "match"),
    [
        (["telecommands", 1, "colour"], "red", False, r"telecommands\[1\].*unknown key\(s\) colour"),
        (["telecommands", 5, "max"], None, True, r"telecommands\[5\].*setpoint_k.*needs key\(s\) max"),
        (["telecommands", 0, "description"], None, True, r"telecommands\[0\].*missing key\(s\) description"),
        (["telecommands", 5, "type"], "double", False, r"setpoint_k\)\.type: 'double'"),
        (["telecommands", 5, "min"], 300.0, False, "min < max"),
        (["telecommands", 5, "min"], float("nan"), False, r"setpoint_k\)\.min: expected a finite number"),
        (["telecommands", 5, "choices"], ["a"], False, "do not apply to type float"),
        (["telecommands", 1, "name"], "mode", False, "duplicated name 'mode'"),
        (["telecommands", 5, "modes"], ["IMAGING", "WARP"], False, "unknown mode"),
        (["telecommands", 5, "modes"], [False, "IMAGING"], False, "quote OFF"),
        (["telecommands", 5, "target"], "plant", False, "target: 'plant'"),
        (["telecommands", 5, "parameter"], None, False, "must name the parameter"),
        (["telemetry", 0, "unit"], None, True, r"telemetry\[0\].*missing key\(s\) unit"),
        (["telemetry", 0, "type"], "double", False, r"telemetry\[0\].*type"),
        (["telemetry", 2, "warn_high"], 3.0, False, "limits only apply to numeric"),
        (["events", 0, "severity"], "LOUD", False, "severity: 'LOUD'"),
        (["events", 0, "format"], "TC {0}", False, "plain name"),
        (["events", 0, "format"], "TC {oops", False, r"events\[0\].*format"),
        (["version"], 2, False, "version"),
        (["modes"], ["OFF"], False, "modes: must be exactly"),
        (["extra"], 1, False, "unknown key\\(s\\) extra"),
    ],
)
def test_bad_dictionary_refused_naming_key(path, value, delete, match):
    with pytest.raises(ConfigError, match=match):
        parse_dictionary(_mutated(path, value, delete), "dict")


def test_bad_yaml_file_refused(tmp_path):
    bad = tmp_path / "d.yaml"
    bad.write_text("telecommands: [\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_dictionary(bad)


def test_modes_constant():
    assert D.modes == MODES
