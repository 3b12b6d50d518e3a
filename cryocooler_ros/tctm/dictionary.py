"""The one TC/TM/event dictionary (``config/tctm_dictionary.yaml``): strict loading and rendering.

Every key of the YAML is checked: an unknown or missing key, a wrong type, an inconsistent range or a duplicated
name is refused with a :class:`ConfigError` naming the entry and the key. Nothing else in the package lists
telecommands, telemetry channels or events.
"""

from __future__ import annotations

import math
import os
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..config import config_path, read_yaml
from ..errors import ConfigError

__all__ = [
    "MODES",
    "SEVERITIES",
    "EventDef",
    "TcDef",
    "TcTmDictionary",
    "TmChannelDef",
    "load_dictionary",
    "markdown_table",
]

MODES: tuple[str, ...] = ("OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP", "SAFE")
"""Every operating mode, in the order the docs list them."""

SEVERITIES: tuple[str, ...] = ("DEBUG", "INFO", "WARNING", "ERROR")
TC_TYPES: tuple[str, ...] = ("float", "enum", "none")
TM_TYPES: tuple[str, ...] = ("float", "int", "bool", "str")
TARGETS: tuple[str, ...] = ("gateway", "controller", "load_injector")
LIMIT_KEYS: tuple[str, ...] = ("warn_low", "warn_high", "error_low", "error_high")

_TC_KEYS = {"name", "type", "unit", "min", "max", "min_exclusive", "max_exclusive", "choices", "modes", "target",
            "parameter", "description"}
_TC_REQUIRED = {"name", "type", "modes", "target", "parameter", "description"}
_TC_BY_TYPE = {"float": {"unit", "min", "max"}, "enum": {"choices"}, "none": set()}
_TC_FORBIDDEN = {"float": {"choices"}, "enum": {"min", "max", "min_exclusive", "max_exclusive"},
                 "none": {"unit", "min", "max", "min_exclusive", "max_exclusive", "choices"}}
_TM_KEYS = {"name", "type", "unit", "description", *LIMIT_KEYS}
_TM_REQUIRED = {"name", "type", "unit", "description"}
_EV_KEYS = {"name", "severity", "format"}
_TOP_KEYS = {"version", "modes", "telecommands", "telemetry", "events"}


@dataclass(frozen=True)
class TcDef:
    """One telecommand: argument type and range, where it is allowed and what it sets.

    ``kind`` is ``float`` (``unit``, inclusive ``min``/``max`` unless ``*_exclusive``), ``enum`` (``choices``) or
    ``none`` (no argument). ``target`` is ``gateway``, ``controller`` or ``load_injector``; ``parameter`` is the
    target's parameter the TC sets (``None`` for gateway actions).
    """

    name: str
    kind: str
    description: str
    modes: tuple[str, ...]
    target: str
    parameter: str | None = None
    unit: str = ""
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    choices: tuple[str, ...] = ()

    @property
    def valued(self) -> bool:
        """True if the TC carries an argument."""
        return self.kind != "none"

    def describe_argument(self) -> str:
        """The argument as the docs show it, e.g. ``[0, 1) 1`` or ``OFF|COOLDOWN``; ``-`` for none."""
        if self.kind == "enum":
            return "|".join(self.choices)
        if self.kind == "none":
            return "-"
        lo = "(" if self.min_exclusive else "["
        hi = ")" if self.max_exclusive else "]"
        unit = "" if self.unit in ("", "1") else f" {self.unit}"
        return f"{lo}{self.min:g}, {self.max:g}{hi}{unit}"


@dataclass(frozen=True)
class TmChannelDef:
    """One telemetry channel with optional static limits (a value strictly beyond a limit is WARN / ERROR)."""

    name: str
    kind: str
    unit: str
    description: str
    warn_low: float | None = None
    warn_high: float | None = None
    error_low: float | None = None
    error_high: float | None = None

    @property
    def limited(self) -> bool:
        """True if the channel has any static limit (else :meth:`limit_state` is always ``OK``)."""
        return any(getattr(self, k) is not None for k in LIMIT_KEYS)

    def limit_state(self, value: Any) -> str:
        """``OK``, ``WARN`` or ``ERROR`` for ``value`` against the limits (non-numbers and ``None`` are ``OK``)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return "OK"
        if (self.error_low is not None and value < self.error_low) or (
            self.error_high is not None and value > self.error_high
        ):
            return "ERROR"
        if (self.warn_low is not None and value < self.warn_low) or (
            self.warn_high is not None and value > self.warn_high
        ):
            return "WARN"
        return "OK"

    def describe_limits(self) -> str:
        """Limits as the docs show them, ``-`` when there are none."""
        parts = [f"{k} {getattr(self, k):g}" for k in LIMIT_KEYS if getattr(self, k) is not None]
        return ", ".join(parts) if parts else "-"


@dataclass(frozen=True)
class EventDef:
    """One event: severity and a ``str.format`` string with named fields (``fields``) carrying units."""

    name: str
    severity: str
    format: str
    fields: tuple[str, ...]

    def render(self, values: Mapping[str, Any]) -> str:
        """The message for ``values``; the keys must be exactly :attr:`fields` (a programming error otherwise)."""
        if set(values) != set(self.fields):
            raise ConfigError(f"event {self.name}: fields {sorted(values)} do not match {sorted(self.fields)}")
        return self.format.format(**values)


@dataclass(frozen=True)
class TcTmDictionary:
    """The loaded dictionary: telecommands, telemetry channels and events by name (file order kept)."""

    telecommands: Mapping[str, TcDef]
    telemetry: Mapping[str, TmChannelDef]
    events: Mapping[str, EventDef]
    modes: tuple[str, ...] = MODES
    source: str = ""

    def tc(self, name: str) -> TcDef:
        """The telecommand ``name``; :class:`KeyError` if unknown."""
        return self.telecommands[name]

    def event(self, name: str) -> EventDef:
        """The event ``name``; :class:`KeyError` if unknown."""
        return self.events[name]


# ---------------------------------------------------------------------------------------------------------------
def check_keys(entry: Any, allowed: set[str], required: set[str], where: str) -> None:
    """Refuse a non-mapping, unknown keys or missing keys, naming them and ``where`` (ConfigError)."""
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(entry).__name__}")
    bad = sorted(str(k) for k in entry if k not in allowed)
    if bad:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(bad)}; allowed: {', '.join(sorted(allowed))}")
    missing = sorted(required - set(entry))
    if missing:
        raise ConfigError(f"{where}: missing key(s) {', '.join(missing)}")


def _str(entry: Mapping[str, Any], key: str, where: str, *, empty: bool = True) -> str:
    value = entry[key]
    if not isinstance(value, str) or (not empty and not value):
        raise ConfigError(f"{where}.{key}: expected a{'' if empty else ' non-empty'} string, got {value!r}")
    return value


def _number(entry: Mapping[str, Any], key: str, where: str) -> float | None:
    value = entry.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}.{key}: expected a finite number, got {value!r}")
    return float(value)


def _bool(entry: Mapping[str, Any], key: str, where: str) -> bool:
    value = entry.get(key, False)
    if not isinstance(value, bool):
        raise ConfigError(f"{where}.{key}: expected true or false, got {value!r}")
    return value


def _str_list(entry: Mapping[str, Any], key: str, where: str) -> tuple[str, ...]:
    value = entry[key]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        hint = " (quote OFF: YAML reads it as false)" if isinstance(value, list) and False in value else ""
        raise ConfigError(f"{where}.{key}: expected a non-empty list of strings, got {value!r}{hint}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{where}.{key}: duplicated entries in {value!r}")
    return tuple(value)


def _name(entry: Mapping[str, Any], where: str, seen: set[str]) -> str:
    name = _str(entry, "name", where, empty=False)
    if not name.isidentifier():
        raise ConfigError(f"{where}.name: {name!r} is not an identifier")
    if name in seen:
        raise ConfigError(f"{where}.name: duplicated name {name!r}")
    seen.add(name)
    return name


def _parse_tc(entry: Any, where: str, seen: set[str]) -> TcDef:
    check_keys(entry, _TC_KEYS, _TC_REQUIRED, where)
    name = _name(entry, where, seen)
    where = f"{where} ({name})"
    kind = _str(entry, "type", where)
    if kind not in TC_TYPES:
        raise ConfigError(f"{where}.type: {kind!r} is not one of {', '.join(TC_TYPES)}")
    missing = sorted(_TC_BY_TYPE[kind] - set(entry))
    if missing:
        raise ConfigError(f"{where}: type {kind} needs key(s) {', '.join(missing)}")
    extra = sorted(_TC_FORBIDDEN[kind] & set(entry))
    if extra:
        raise ConfigError(f"{where}: key(s) {', '.join(extra)} do not apply to type {kind}")
    modes = _str_list(entry, "modes", where)
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        raise ConfigError(f"{where}.modes: unknown mode(s) {', '.join(unknown)}; modes: {', '.join(MODES)}")
    target = _str(entry, "target", where)
    if target not in TARGETS:
        raise ConfigError(f"{where}.target: {target!r} is not one of {', '.join(TARGETS)}")
    parameter = entry["parameter"]
    if parameter is not None and (not isinstance(parameter, str) or not parameter):
        raise ConfigError(f"{where}.parameter: expected a parameter name or null, got {parameter!r}")
    if target != "gateway" and parameter is None:
        raise ConfigError(f"{where}.parameter: a TC for the {target} must name the parameter it sets")
    kwargs: dict[str, Any] = {}
    if kind == "float":
        lo, hi = _number(entry, "min", where), _number(entry, "max", where)
        if lo is None or hi is None or not lo < hi:
            raise ConfigError(f"{where}: need finite min < max, got min {entry['min']!r}, max {entry['max']!r}")
        kwargs = {"unit": _str(entry, "unit", where), "min": lo, "max": hi,
                  "min_exclusive": _bool(entry, "min_exclusive", where),
                  "max_exclusive": _bool(entry, "max_exclusive", where)}
    elif kind == "enum":
        kwargs = {"choices": _str_list(entry, "choices", where)}
    return TcDef(name=name, kind=kind, description=_str(entry, "description", where, empty=False), modes=modes,
                 target=target, parameter=parameter, **kwargs)


def _parse_tm(entry: Any, where: str, seen: set[str]) -> TmChannelDef:
    check_keys(entry, _TM_KEYS, _TM_REQUIRED, where)
    name = _name(entry, where, seen)
    where = f"{where} ({name})"
    kind = _str(entry, "type", where)
    if kind not in TM_TYPES:
        raise ConfigError(f"{where}.type: {kind!r} is not one of {', '.join(TM_TYPES)}")
    limits = {k: _number(entry, k, where) for k in LIMIT_KEYS}
    if kind not in ("float", "int") and any(v is not None for v in limits.values()):
        raise ConfigError(f"{where}: limits only apply to numeric channels, not {kind}")
    for lo, hi in (("warn_low", "warn_high"), ("error_low", "error_high"), ("error_low", "warn_low"),
                   ("warn_high", "error_high")):
        if limits[lo] is not None and limits[hi] is not None and not limits[lo] <= limits[hi]:
            raise ConfigError(f"{where}: {lo} {limits[lo]:g} must not exceed {hi} {limits[hi]:g}")
    return TmChannelDef(name=name, kind=kind, unit=_str(entry, "unit", where),
                        description=_str(entry, "description", where, empty=False), **limits)


def _parse_event(entry: Any, where: str, seen: set[str]) -> EventDef:
    check_keys(entry, _EV_KEYS, _EV_KEYS, where)
    name = _name(entry, where, seen)
    where = f"{where} ({name})"
    severity = _str(entry, "severity", where)
    if severity not in SEVERITIES:
        raise ConfigError(f"{where}.severity: {severity!r} is not one of {', '.join(SEVERITIES)}")
    fmt = _str(entry, "format", where, empty=False)
    try:
        fields = []
        for _, field_name, _, _ in string.Formatter().parse(fmt):
            if field_name is None:
                continue
            if not field_name.isidentifier():
                raise ConfigError(f"{where}.format: field {field_name!r} must be a plain name")
            if field_name not in fields:
                fields.append(field_name)
    except ValueError as exc:
        raise ConfigError(f"{where}.format: {exc}") from None
    return EventDef(name=name, severity=severity, format=fmt, fields=tuple(fields))


def _section(data: Mapping[str, Any], key: str, parse: Any, where: str) -> dict[str, Any]:
    entries = data[key]
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{where}: '{key}' must be a non-empty list")
    seen: set[str] = set()
    out: dict[str, Any] = {}
    for i, entry in enumerate(entries):
        item = parse(entry, f"{where}: {key}[{i}]", seen)
        out[item.name] = item
    return out


def parse_dictionary(data: Any, source: str = "<dictionary>") -> TcTmDictionary:
    """Validate an already-parsed dictionary document (see :func:`load_dictionary`)."""
    check_keys(data, _TOP_KEYS, _TOP_KEYS, source)
    if data["version"] != 1 or isinstance(data["version"], bool):
        raise ConfigError(f"{source}.version: only version 1 is known, got {data['version']!r}")
    modes = _str_list(data, "modes", source)
    if modes != MODES:
        raise ConfigError(f"{source}.modes: must be exactly {list(MODES)} (the mode machine's modes), got {modes!r}")
    tcs = _section(data, "telecommands", _parse_tc, source)
    tms = _section(data, "telemetry", _parse_tm, source)
    evs = _section(data, "events", _parse_event, source)
    if "mode" in tcs and not set(tcs["mode"].choices) <= set(MODES):
        raise ConfigError(f"{source}: TC mode choices {tcs['mode'].choices} must be modes")
    return TcTmDictionary(telecommands=tcs, telemetry=tms, events=evs, modes=modes, source=source)


def load_dictionary(path: str | os.PathLike[str] | None = None) -> TcTmDictionary:
    """Load and strictly validate the dictionary (default: the shipped ``config/tctm_dictionary.yaml``)."""
    path = config_path("tctm_dictionary.yaml") if path is None else path
    return parse_dictionary(read_yaml(path), str(path))


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(dictionary: TcTmDictionary | None = None, sections: Sequence[str] = ("tc", "tm", "events")) -> str:
    """Markdown tables of the telecommands, telemetry channels and events (the README's TC/TM table)."""
    d = dictionary or load_dictionary()
    out: list[str] = []
    if "tc" in sections:
        out += ["| Telecommand | Argument | Allowed in | Target | Description |", "|---|---|---|---|---|"]
        for tc in d.telecommands.values():
            modes = "all" if set(tc.modes) == set(d.modes) else ", ".join(tc.modes)
            target = tc.target + (f" `{tc.parameter}`" if tc.parameter and tc.target != "gateway" else "")
            out.append(f"| `{tc.name}` | {_cell(tc.describe_argument())} | {modes} | {target} | "
                       f"{_cell(tc.description)} |")
        out.append("")
    if "tm" in sections:
        out += ["| Telemetry | Type | Unit | Limits | Description |", "|---|---|---|---|---|"]
        for ch in d.telemetry.values():
            out.append(f"| `{ch.name}` | {ch.kind} | {ch.unit or '-'} | {ch.describe_limits()} | "
                       f"{_cell(ch.description)} |")
        out.append("")
    if "events" in sections:
        out += ["| Event | Severity | Format |", "|---|---|---|"]
        for ev in d.events.values():
            out.append(f"| `{ev.name}` | {ev.severity} | `{_cell(ev.format)}` |")
        out.append("")
    return "\n".join(out)
