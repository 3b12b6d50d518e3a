"""Scenario files: one YAML document describing a whole emulator run (see ``docs/scenarios.md``).

A scenario gives the run's duration and time mode, the initial state, a TC script (inline steps or a file, in the
format of :mod:`cryocooler_ros.tctm.script`, passed through unparsed), load events (named profiles of
``config/loads`` or inline profiles of :mod:`cryocooler_ros.load.profiles`), plant and controller parameter
overrides, and what to record. :func:`load_scenario` checks all of it strictly and returns a frozen
:class:`Scenario`; any problem raises :class:`ConfigError`/:class:`RangeError` naming the file and the key.

Parameter overrides are checked here for shape only (dotted names, scalar values); the runner checks them
against the plant's or controller's ParamSpecs with :func:`check_overrides`.
"""

from __future__ import annotations

import copy
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .config import config_path, read_yaml, share_dir
from .errors import ConfigError, RangeError
from .load.profiles import Profile, check_profile_name, load_profile_file, profile_from_dict
from .paramspec import ParamSpec, check_value, validate_params
from .tctm.modes import COMMANDABLE

__all__ = [
    "DEFAULT_CSV_CHANNELS",
    "TIME_MODES",
    "InitialState",
    "LoadEvent",
    "PlantOverrides",
    "RecordSpec",
    "Scenario",
    "check_overrides",
    "load_scenario",
    "parse_scenario",
    "scenario_path",
    "shipped_scenarios",
]

TIME_MODES: tuple[str, ...] = ("sim", "real")
DEFAULT_CSV_CHANNELS: tuple[str, ...] = ("cold_tip_k", "setpoint_k", "filtered_setpoint_k", "current_a", "load_w",
                                         "mode")
"""CSV channels recorded when a scenario's ``record`` does not list its own."""

_TOP_REQUIRED = frozenset({"name", "duration_s", "initial_state"})
_TOP_OPTIONAL = frozenset({"description", "time_mode", "tc_script", "load", "plant", "controller", "record"})
_INITIAL_KEYS = frozenset({"cold_tip_k", "mode"})
_PLANT_KEYS = frozenset({"parameters", "sensor_noise", "seed"})
_CONTROLLER_KEYS = frozenset({"parameters"})
_RECORD_KEYS = frozenset({"topics", "csv_channels", "plots"})
_EVENT_KEYS = frozenset({"at_s", "profile", "inline"})

_NAME_RE = re.compile(r"^[a-z0-9_]+$")
_DOTTED_RE = re.compile(r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)*$")
_TOPIC_RE = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_CHANNEL_RE = re.compile(r"^[a-z_][a-z0-9_]*$")

_DURATION = ParamSpec("duration_s", "float", 3600.0, "simulated (or real) length of the run", "s", 1.0, 7 * 86400.0)
_COLD_TIP = ParamSpec("initial_state.cold_tip_k", "float", 300.0, "cold-tip temperature at t = 0", "K", 1.0, 400.0)
_SEED = ParamSpec("plant.seed", "int", 0, "seed of the plant's sensor noise", "", 0, 2**63 - 1)


@dataclass(frozen=True)
class InitialState:
    """State at ``t = 0``: the cold-tip temperature (K) and the gateway's mode before any TC."""

    cold_tip_k: float
    mode: str


@dataclass(frozen=True)
class LoadEvent:
    """At scenario time ``at_s`` (s) the load injector starts ``profile``.

    ``name`` is the profile's name: the ``config/loads`` file stem for a named profile, ``<scenario>_load<i>`` for
    an inline one (``inline`` tells which), so the runner can register inline ones with the injector.
    """

    at_s: float
    name: str
    profile: Profile
    inline: bool


@dataclass(frozen=True)
class PlantOverrides:
    """Plant parameter overrides (dotted name to value), sensor noise on/off and seed (``None`` = as configured)."""

    parameters: Mapping[str, Any]
    sensor_noise: bool | None
    seed: int | None


@dataclass(frozen=True)
class RecordSpec:
    """What to record: ``topics`` (``None`` = all), the CSV channels and whether to write PNG plots."""

    topics: tuple[str, ...] | None
    csv_channels: tuple[str, ...]
    plots: bool


@dataclass(frozen=True, eq=False)
class Scenario:
    """A checked scenario (see the module docstring and ``docs/scenarios.md``)."""

    name: str
    description: str
    duration_s: float
    time_mode: str
    initial_state: InitialState
    tc_script: tuple[Mapping[str, Any], ...] | Path
    load: tuple[LoadEvent, ...]
    plant: PlantOverrides
    controller_overrides: Mapping[str, Any]
    record: RecordSpec
    path: Path | None = None

    def tc_script_data(self) -> list[dict[str, Any]] | Path:
        """The TC script for :mod:`cryocooler_ros.tctm.script`: a fresh list of step dicts, or the file's path."""
        if isinstance(self.tc_script, Path):
            return self.tc_script
        return [copy.deepcopy(dict(step)) for step in self.tc_script]

    def load_profiles(self) -> dict[str, Profile]:
        """``{name: profile}`` of every load event (what the injector must know before the run)."""
        return {ev.name: ev.profile for ev in self.load}


# --- checking helpers -------------------------------------------------------------------------------------------


def _mapping(value: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{key}: expected a mapping, got {type(value).__name__}")
    return value


def _keys(data: Mapping[str, Any], key: str, required: frozenset[str], optional: frozenset[str]) -> None:
    allowed = required | optional
    prefix = f"{key}." if key else ""
    unknown = sorted(str(k) for k in set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(prefix + k for k in unknown)}; allowed: {', '.join(sorted(allowed))}"
        )
    missing = sorted(required - set(data))
    if missing:
        raise ConfigError(f"missing key(s) {', '.join(prefix + k for k in missing)}")


def _string(value: Any, key: str, pattern: re.Pattern[str] | None = None, what: str = "") -> str:
    if not isinstance(value, str) or (pattern is not None and not pattern.match(value)):
        raise ConfigError(f"{key}: {value!r} is not {what or 'a string'}")
    return value


def _bool(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    return value


def _time(value: Any, key: str, duration_s: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: expected a number of seconds, got {value!r}")
    if not math.isfinite(value) or not 0.0 <= value <= duration_s:
        raise RangeError(f"{key}: {value!r} is outside [0, duration_s = {duration_s:g}] s")
    return float(value)


def _overrides(value: Any, key: str) -> Mapping[str, Any]:
    """A mapping of dotted parameter names to scalars (or lists of numbers), read-only."""
    data = _mapping(value, key)
    out: dict[str, Any] = {}
    for name, item in data.items():
        _string(name, f"{key}", _DOTTED_RE, "a dotted parameter name (e.g. gains.kp)")
        label = f"{key}.{name}"
        if isinstance(item, float) and not math.isfinite(item):
            raise RangeError(f"{label}: {item!r} is not finite")
        if isinstance(item, list):
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in item):
                raise ConfigError(f"{label}: a list override must hold finite numbers only")
            item = tuple(item)
        elif not isinstance(item, (bool, int, float, str)):
            raise ConfigError(f"{label}: expected a number, bool, string or list of numbers, got {item!r}")
        out[name] = item
    return MappingProxyType(out)


def _initial_state(value: Any) -> InitialState:
    data = _mapping(value, "initial_state")
    _keys(data, "initial_state", _INITIAL_KEYS, frozenset())
    cold = check_value(_COLD_TIP, data["cold_tip_k"])
    mode = data["mode"]
    if mode not in COMMANDABLE:
        raise RangeError(f"initial_state.mode: {mode!r} is not one of {', '.join(COMMANDABLE)}")
    return InitialState(cold_tip_k=cold, mode=mode)


def _tc_script(value: Any, base: Path | None) -> tuple[Mapping[str, Any], ...] | Path:
    if isinstance(value, str):
        if not value:
            raise ConfigError("tc_script: empty file name")
        path = Path(value)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise ConfigError(f"tc_script: file {value!r} not found (looked for {path})")
        return path
    if not isinstance(value, list):
        raise ConfigError(f"tc_script: expected a list of steps or a file name, got {type(value).__name__}")
    steps = []
    for i, step in enumerate(value):
        if not isinstance(step, Mapping) or not step:
            raise ConfigError(f"tc_script[{i}]: expected a non-empty mapping (a TC script step), got {step!r}")
        steps.append(MappingProxyType(copy.deepcopy(dict(step))))
    return tuple(steps)


def _load_events(value: Any, scenario_name: str, duration_s: float, loads_dir: Path) -> tuple[LoadEvent, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        value = [{"at_s": 0.0, "profile": value}]
    if not isinstance(value, list):
        raise ConfigError(f"load: expected a profile name or a list of load events, got {type(value).__name__}")
    events: list[LoadEvent] = []
    last = -math.inf
    for i, raw in enumerate(value):
        key = f"load[{i}]"
        data = _mapping(raw, key)
        _keys(data, key, frozenset({"at_s"}), _EVENT_KEYS - {"at_s"})
        at_s = _time(data["at_s"], f"{key}.at_s", duration_s)
        if at_s < last:
            raise RangeError(f"{key}.at_s: {at_s:g} s is before the previous event's {last:g} s")
        last = at_s
        if ("profile" in data) == ("inline" in data):
            raise ConfigError(f"{key}: give exactly one of profile (a config/loads name) or inline (a profile)")
        if "profile" in data:
            name = check_profile_name(data["profile"], f"{key}.profile")
            path = loads_dir / f"{name}.yaml"
            if not path.is_file():
                known = ", ".join(sorted(p.stem for p in loads_dir.glob("*.yaml"))) or "none"
                raise ConfigError(f"{key}.profile: {name!r} is not a profile in {loads_dir}; known: {known}")
            events.append(LoadEvent(at_s, name, load_profile_file(path), inline=False))
        else:
            profile = profile_from_dict(data["inline"], where=f"{key}.inline")
            events.append(LoadEvent(at_s, f"{scenario_name}_load{i}", profile, inline=True))
    return tuple(events)


def _plant(value: Any) -> PlantOverrides:
    if value is None:
        value = {}
    data = _mapping(value, "plant")
    _keys(data, "plant", frozenset(), _PLANT_KEYS)
    noise = data.get("sensor_noise")
    seed = data.get("seed")
    return PlantOverrides(
        parameters=_overrides(data.get("parameters", {}), "plant.parameters"),
        sensor_noise=None if noise is None else _bool(noise, "plant.sensor_noise"),
        seed=None if seed is None else check_value(_SEED, seed),
    )


def _controller(value: Any) -> Mapping[str, Any]:
    if value is None:
        value = {}
    data = _mapping(value, "controller")
    _keys(data, "controller", frozenset(), _CONTROLLER_KEYS)
    return _overrides(data.get("parameters", {}), "controller.parameters")


def _record(value: Any) -> RecordSpec:
    if value is None:
        value = {}
    data = _mapping(value, "record")
    _keys(data, "record", frozenset(), _RECORD_KEYS)
    topics_raw = data.get("topics", "all")
    if topics_raw == "all":
        topics = None
    elif isinstance(topics_raw, list) and topics_raw:
        topics = tuple(_string(t, f"record.topics[{i}]", _TOPIC_RE, "a ROS topic name")
                       for i, t in enumerate(topics_raw))
    else:
        raise ConfigError(f"record.topics: expected 'all' or a non-empty list of topic names, got {topics_raw!r}")
    chans_raw = data.get("csv_channels", list(DEFAULT_CSV_CHANNELS))
    if not isinstance(chans_raw, list):
        raise ConfigError(f"record.csv_channels: expected a list of channel names, got {chans_raw!r}")
    chans = tuple(_string(c, f"record.csv_channels[{i}]", _CHANNEL_RE, "a channel name (e.g. cold_tip_k)")
                  for i, c in enumerate(chans_raw))
    if len(set(chans)) != len(chans):
        raise ConfigError("record.csv_channels: a channel is listed twice")
    return RecordSpec(topics=topics, csv_channels=chans, plots=_bool(data.get("plots", True), "record.plots"))


# --- public API -------------------------------------------------------------------------------------------------


def parse_scenario(data: Any, *, base_dir: Path | None = None, loads_dir: Path | None = None,
                   path: Path | None = None) -> Scenario:
    """Check a scenario's mapping form; ``base_dir`` resolves a relative ``tc_script`` file, ``loads_dir`` named
    load profiles (default: the package's ``config/loads``)."""
    data = _mapping(data, "scenario")
    _keys(data, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = _string(data["name"], "name", _NAME_RE, "a scenario name (lower-case letters, digits and _)")
    description = data.get("description", "")
    _string(description, "description")
    duration = check_value(_DURATION, data["duration_s"])
    time_mode = data.get("time_mode", "sim")
    if time_mode not in TIME_MODES:
        raise RangeError(f"time_mode: {time_mode!r} is not one of {', '.join(TIME_MODES)}")
    loads = loads_dir if loads_dir is not None else share_dir() / "config" / "loads"
    return Scenario(
        name=name,
        description=description,
        duration_s=duration,
        time_mode=time_mode,
        initial_state=_initial_state(data["initial_state"]),
        tc_script=_tc_script(data.get("tc_script", []), base_dir),
        load=_load_events(data.get("load"), name, duration, loads),
        plant=_plant(data.get("plant")),
        controller_overrides=_controller(data.get("controller")),
        record=_record(data.get("record")),
        path=path,
    )


def load_scenario(path: str | os.PathLike[str], *, loads_dir: Path | None = None) -> Scenario:
    """Read and check a scenario file; every error names the file and the offending key."""
    p = Path(path)
    data = read_yaml(p)
    try:
        return parse_scenario(data, base_dir=p.parent, loads_dir=loads_dir, path=p)
    except (ConfigError, RangeError) as exc:
        raise type(exc)(f"{p}: {exc}") from None


def scenario_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A scenario file: an existing path as given, else ``config/scenarios/<name>.yaml`` of the package."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    stem = p.name[:-5] if p.name.endswith(".yaml") else p.name
    return config_path(f"scenarios/{stem}.yaml")


def shipped_scenarios() -> list[Path]:
    """Every scenario file shipped in ``config/scenarios``, sorted by name."""
    return sorted((share_dir() / "config" / "scenarios").glob("*.yaml"))


def check_overrides(overrides: Mapping[str, Any], specs: Iterable[ParamSpec], where: str) -> dict[str, Any]:
    """Check overrides against a node's ParamSpecs (unknown names, types, ranges); returns the converted values."""
    checked = validate_params(dict(overrides), specs, require_all=False, where=where)
    return {name: checked[name] for name in overrides}
