"""The gateway's logic: TC verification, operating modes, health monitoring and housekeeping, without ROS.

The ``tctm_gateway`` node holds one :class:`GatewayCore` and only moves data: TCs in (service / parameter calls ->
:meth:`GatewayCore.submit_tc`), telemetry samples in (:meth:`GatewayCore.on_sample`), housekeeping packets out at
``tm.rate_hz`` (:meth:`GatewayCore.housekeeping`), what to command the controller and the load injector
(:meth:`GatewayCore.controller_targets`, :meth:`GatewayCore.load_injector_targets`) and events
(:meth:`GatewayCore.pop_events`). Time is whatever clock the caller uses (seconds, non-decreasing).
"""

from __future__ import annotations

import copy
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ConfigError, RangeError
from ..paramspec import defaults, validate_params
from .dictionary import TcDef, TcTmDictionary, load_dictionary
from .health import HealthEvent, HealthMonitor, Sample, finite_or_none
from .modes import MODE_PROFILES, ModeMachine, controller_targets_for
from .params import GATEWAY_PARAMS
from .verification import TcDispatcher, TcRejected, TcResult, parse_argument

__all__ = ["INPUT_CHANNELS", "Event", "GatewayCore"]

INPUT_CHANNELS: tuple[str, ...] = ("cold_tip_k", "sensor_valid", "filtered_setpoint_k", "current_a", "power_w",
                                   "stroke_m", "drive_current_a", "load_w", "saturated")
"""Keys :meth:`GatewayCore.on_sample` accepts (all optional; ``sensor_valid`` and ``saturated`` are bools)."""
_INPUT_SET = frozenset(INPUT_CHANNELS)

_NUMERIC_INPUTS = frozenset({"filtered_setpoint_k", "current_a", "power_w", "stroke_m", "drive_current_a", "load_w"})
_GATEWAY_ACTIONS = ("mode", "noop", "reset_counters", "clear_safe", "enter_safe")
_RANK = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}  # health levels, least severe first


@dataclass(frozen=True)
class Event:
    """One event: dictionary name, severity, rendered message, time (s) and the named fields."""

    name: str
    severity: str
    message: str
    time_s: float
    fields: Mapping[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        out = asdict(self)
        out["fields"] = dict(self.fields)
        return out


class GatewayCore:
    """Dispatcher + mode machine + health monitor + housekeeping.

    Parameters
    ----------
    params : flat gateway parameters (see :mod:`.params`); ``None`` uses the defaults. Validated against
        :data:`GATEWAY_PARAMS` and, for the TC-named ones, against the dictionary (incl. exclusive bounds and the
        cross-field checks); a bad value raises :class:`ConfigError` / :class:`RangeError` naming the key.
    dictionary : the TC/TM/event dictionary; ``None`` loads the shipped one.
    time_s : start time (s).
    """

    def __init__(self, params: Mapping[str, Any] | None = None, dictionary: TcTmDictionary | None = None,
                 time_s: float = 0.0, max_queued_events: int = 10000) -> None:
        self.dictionary = dictionary or load_dictionary()
        p = defaults(GATEWAY_PARAMS) if params is None else validate_params(params, GATEWAY_PARAMS, where="gateway")
        self.params = dict(p)
        self.settings: dict[str, Any] = {}  # replaced by an accepted TC, never changed in place (see _targets)
        for tc in self.dictionary.telecommands.values():
            if tc.target == "gateway" and tc.parameter is None:
                if tc.name not in _GATEWAY_ACTIONS:
                    raise ConfigError(f"dictionary TC {tc.name}: gateway action without a handler")
                continue
            if tc.name not in p:
                raise ConfigError(f"dictionary TC {tc.name}: no gateway parameter {tc.name!r} with its initial value")
            try:
                self.settings[tc.name] = parse_argument(tc, p[tc.name])
            except TcRejected as rej:
                raise RangeError(f"gateway parameter {tc.name}: {rej.reason}") from None
        try:
            self._cross_check(self.settings)
        except TcRejected as rej:
            raise ConfigError(f"gateway parameters: {rej.reason}") from None
        self.time_s = float(time_s)
        self.modes = ModeMachine(p["initial_mode"], p["safe.exit_mode"], self.time_s)
        self.health = HealthMonitor(self.params)
        self.dispatcher = TcDispatcher(self.dictionary, lambda: self.modes.mode, self._execute, self._emit)
        self._events: deque[Event] = deque(maxlen=max_queued_events)
        self.events_dropped = 0
        self.hk_sequence = 0
        self.samples = 0
        self.tm_invalid = 0
        self.latest: dict[str, Any] = {k: None for k in INPUT_CHANNELS}
        self.time_in_band_s = 0.0
        self._band_last_s: float | None = None
        self._handover_count = 0
        self._last_sample_s: float | None = None
        self._limited = tuple(ch for ch in self.dictionary.telemetry.values() if ch.limited)
        self._load_tcs = tuple(tc for tc in self.dictionary.telecommands.values() if tc.target == "load_injector")
        self._targets: tuple[str, Mapping[str, Any], dict[str, Any]] | None = None  # (mode, settings, targets)
        missing = set(self.dictionary.telemetry) ^ set(self._packet(self.time_s))
        if missing:
            raise ConfigError(f"housekeeping and dictionary telemetry differ in: {', '.join(sorted(missing))}")

    # -- public API -----------------------------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        """Current operating mode."""
        return self.modes.mode

    @property
    def tm_period_s(self) -> float:
        """Housekeeping period (s), 1 / ``tm.rate_hz``."""
        return 1.0 / self.params["tm.rate_hz"]

    def submit_tc(self, name: str, value: object = None, time_s: float | None = None) -> TcResult:
        """Verify and execute one telecommand; never raises for bad input (see :mod:`.verification`)."""
        if time_s is not None and isinstance(time_s, (int, float)) and math.isfinite(time_s):
            self.time_s = max(self.time_s, float(time_s))
        return self.dispatcher.submit(name, value)

    def on_sample(self, time_s: float, telemetry: Mapping[str, Any]) -> None:
        """Take one telemetry sample (keys from :data:`INPUT_CHANNELS`), run health checks and mode logic.

        Absurd values (±inf, wrong type, a temperature NaN or outside ``sensor.min_k..max_k``) never raise: they
        make the sample invalid for that channel and count in ``tm_invalid``; ``None`` or NaN in the other channels
        means "not known" (the controller reports NaN so) and is shown as null. A sample older than the previous one is
        dropped (counted). An unknown key is a programming error (:class:`ConfigError`).
        """
        if not _INPUT_SET.issuperset(telemetry):
            unknown = sorted(str(k) for k in telemetry if k not in _INPUT_SET)
            raise ConfigError(f"on_sample: unknown telemetry key(s) {', '.join(unknown)}; known: "
                              f"{', '.join(INPUT_CHANNELS)}")
        t = finite_or_none(time_s)
        if t is None or (self._last_sample_s is not None and t < self._last_sample_s):
            self.tm_invalid += 1
            return
        self._last_sample_s = t
        self.time_s = max(self.time_s, t)
        self.samples += 1
        invalid = False
        temp = finite_or_none(telemetry.get("cold_tip_k"))
        flag = telemetry.get("sensor_valid", True)
        if "cold_tip_k" in telemetry and temp is None:
            invalid = True
        if temp is not None and not self.params["sensor.min_k"] <= temp <= self.params["sensor.max_k"]:
            temp, invalid = None, True
        if flag is not True:
            invalid = invalid or not isinstance(flag, bool)
            temp = None
        reported = "cold_tip_k" in telemetry or "sensor_valid" in telemetry
        if reported:
            self.latest["sensor_valid"] = temp is not None
        if temp is not None:
            self.latest["cold_tip_k"] = temp
        for key, raw in telemetry.items():
            if key in _NUMERIC_INPUTS:
                value = finite_or_none(raw)
                unknown = raw is None or (isinstance(raw, float) and math.isnan(raw))
                invalid = invalid or (value is None and not unknown)
                self.latest[key] = value
        saturated = telemetry.get("saturated")
        if saturated is not None and not isinstance(saturated, bool):
            saturated, invalid = None, True
        self.latest["saturated"] = saturated
        if invalid:
            self.tm_invalid += 1
        sample = Sample(t, temp, self.latest["filtered_setpoint_k"] if "filtered_setpoint_k" in telemetry else None,
                        self.latest["current_a"] if "current_a" in telemetry else None, saturated, reported,
                        self.latest["load_w"] if "load_w" in telemetry else None)
        if reported:
            self._update_band(t, temp)
        self._handle_health(self.health.on_sample(sample, self.mode, self.settings, self._active_setpoint()))
        self._cooldown_logic(temp)

    def tick(self, time_s: float) -> None:
        """Time-based checks without a sample (a silent sensor goes stale); called by :meth:`housekeeping`."""
        t = finite_or_none(time_s)
        if t is None:
            raise RangeError(f"tick: time_s {time_s!r} is not finite")
        self.time_s = max(self.time_s, t)
        self._handle_health(self.health.on_tick(self.time_s, self.mode))

    def housekeeping(self, time_s: float) -> dict[str, Any]:
        """One housekeeping packet (every dictionary telemetry channel); the sequence number advances by one."""
        self.tick(time_s)
        self.hk_sequence += 1
        return self._packet(self.time_s)

    def controller_targets(self) -> dict[str, Any]:
        """What the controller should be set to now (``mode``, ``setpoint_k``, ``structure``, ``kp``, ``ki``,
        ``filter_a``, ``open_loop_current_a``)."""
        return dict(self._current_targets())

    def _current_targets(self) -> dict[str, Any]:
        """:meth:`controller_targets`, kept until the mode or the settings change (read-only)."""
        mode, settings = self.modes.mode, self.settings
        cached = self._targets
        if cached is None or cached[0] != mode or cached[1] is not settings:
            targets = controller_targets_for(mode, settings, self.params["cooldown.current_a"],
                                             self.params["safe.current_a"])
            cached = self._targets = (mode, settings, targets)
        return cached[2]

    def load_injector_targets(self) -> dict[str, Any]:
        """Load-injector parameters set by TCs, by the injector's parameter name."""
        return {tc.parameter: self.settings[tc.name] for tc in self._load_tcs}

    def pop_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        out = list(self._events)
        self._events.clear()
        return out

    def state(self) -> dict[str, Any]:
        """A deep snapshot of everything a TC could change (for tests: a rejected TC leaves it equal)."""
        return copy.deepcopy({
            "mode": self.modes.mode, "previous": self.modes.previous, "since_s": self.modes.since_s,
            "safe_cause": self.modes.safe_cause, "settings": self.settings, "accepted": self.dispatcher.accepted,
            "health": {k: asdict(v) for k, v in self.health.checks.items()},
            "stability_armed": self.health.stability_armed, "stall_ref": self.health.stall_ref,
            "saturated_since_s": self.health.saturated_since_s, "time_in_band_s": self.time_in_band_s,
            "handover_count": self._handover_count, "hk_sequence": self.hk_sequence,
            "targets": self.controller_targets(), "load": self.load_injector_targets(),
        })

    # -- TC execution ---------------------------------------------------------------------------------------------
    def _execute(self, tc: TcDef, value: float | str | None) -> str:
        """Apply a verified TC; raises :class:`TcRejected` before changing anything."""
        name = tc.name
        if name == "mode":
            self.modes.check_command(str(value))
            old, new = self.modes.command(str(value), self.time_s)
            if old == new:
                return f"already in {new}"
            self._mode_changed(old, new, "TC")
            return f"mode {old} -> {new}"
        if name == "noop":
            return "no-op"
        if name == "reset_counters":
            accepted, rejected = self.dispatcher.reset_counters()
            self._emit("COUNTERS_RESET", {"accepted": accepted, "rejected": rejected})
            return f"counters reset (were {accepted} accepted, {rejected} rejected)"
        if name == "clear_safe":
            old, new = self.modes.clear_safe(self.time_s)
            self.health.rearm()
            self._mode_changed(old, new, "clear_safe")
            self._emit("SAFE_LEFT", {"new": new})
            return f"SAFE left -> {new}"
        if name == "enter_safe":
            self._enter_safe("enter_safe")
            return "SAFE entered by command"
        if name == "open_loop_current_a":
            self._check_stroke(float(value))
        candidate = dict(self.settings)
        candidate[name] = value
        self._cross_check(candidate)
        self.settings = candidate
        return f"{name} = {value}"

    def predicted_stroke_m(self, current_a: float) -> float | None:
        """Piston stroke (m) ``current_a`` would give at the present operating point: the plant's reported stroke
        scaled by the current (the stroke is proportional to the coil current at a given state); ``None`` before
        the plant has reported a driven stroke."""
        stroke, drive = self.latest.get("stroke_m"), self.latest.get("drive_current_a")
        if stroke is None or drive is None or drive <= 0.0 or stroke <= 0.0:
            return None
        return current_a * stroke / drive

    def _check_stroke(self, current_a: float) -> None:
        """Over-stroke protection for a commanded current: refuse one whose predicted stroke exceeds the limit."""
        limit = self.params["limits.max_stroke_m"]
        stroke = self.predicted_stroke_m(current_a)
        if stroke is not None and stroke > limit:
            raise TcRejected(f"open_loop_current_a {current_a:g} A would drive the piston stroke to "
                             f"{stroke * 1e3:.3f} mm at the present operating point (over-stroke limit "
                             f"{limit * 1e3:g} mm, limits.max_stroke_m)", "OUT_OF_RANGE")

    @staticmethod
    def _cross_check(s: Mapping[str, Any]) -> None:
        lo, hi = s["cold_tip_low_limit_k"], s["cold_tip_high_limit_k"]
        if not lo < hi:
            raise TcRejected(f"cold_tip_low_limit_k {lo:g} K must be below cold_tip_high_limit_k {hi:g} K")
        for key in ("setpoint_k", "standby_setpoint_k"):
            if not lo < s[key] < hi:
                raise TcRejected(f"{key} {s[key]:g} K must lie inside the cold-tip health limits ({lo:g}, {hi:g}) K")

    # -- modes and health -----------------------------------------------------------------------------------------
    def _active_setpoint(self) -> float:
        return float(self._current_targets()["setpoint_k"])

    def _mode_changed(self, old: str, new: str, cause: str) -> None:
        self._emit("MODE_CHANGED", {"old": old, "new": new, "cause": cause})
        self.time_in_band_s = 0.0
        self._band_last_s = None
        self._handover_count = 0
        self._handle_health(self.health.mode_changed(new))

    def _enter_safe(self, cause: str) -> None:
        old, new = self.modes.enter_safe(cause, self.time_s)
        self._emit("SAFE_ENTERED", {"old": old, "cause": cause, "current_a": self.params["safe.current_a"]})
        self._mode_changed(old, new, cause)

    def _handle_health(self, events: list[HealthEvent]) -> None:
        for ev in events:
            if ev.kind == "violated":
                self._emit("LIMIT_VIOLATED", {"check": ev.check, "count": ev.count, "detail": ev.detail})
                if ev.action == "safe" and self.mode not in ("OFF", "SAFE"):
                    self._enter_safe(ev.check)
            else:
                self._emit("LIMIT_RECOVERED", {"check": ev.check, "detail": ev.detail})

    def _update_band(self, t: float, temp: float | None) -> None:
        inside = (temp is not None and MODE_PROFILES[self.mode].closed_loop
                  and abs(temp - self._active_setpoint()) <= self.settings["stability_band_k"])
        if not inside:
            self.time_in_band_s = 0.0
            self._band_last_s = None
            return
        if self._band_last_s is not None:
            self.time_in_band_s += t - self._band_last_s
        self._band_last_s = t

    def _cooldown_logic(self, temp: float | None) -> None:
        if self.mode != "COOLDOWN" or temp is None:
            return
        setpoint, band = self.settings["setpoint_k"], self.params["cooldown.handover_band_k"]
        if temp - setpoint > band:
            self._handover_count = 0
            return
        self._handover_count += 1
        if self._handover_count >= self.params["cooldown.handover_persistence"]:
            old, new = self.modes.handover(self.time_s)
            self._emit("COOLDOWN_HANDOVER", {"cold_tip_k": temp, "setpoint_k": setpoint, "band_k": band})
            self._mode_changed(old, new, "cool-down hand-over")

    # -- telemetry and events -------------------------------------------------------------------------------------
    def _emit(self, name: str, fields: dict[str, Any]) -> None:
        ev = self.dictionary.event(name)
        if len(self._events) == self._events.maxlen:
            self.events_dropped += 1
        self._events.append(Event(name, ev.severity, ev.render(fields), self.time_s, dict(fields)))

    def _health_level(self, packet: Mapping[str, Any], stale: bool) -> str:
        level = self.health.summary(self.mode, stale)
        if level == "STALE":
            return level
        for ch in self._limited:  # a channel without limits is always OK
            state = ch.limit_state(packet.get(ch.name))
            if _RANK[state] > _RANK[level]:
                level = state
        return level

    def _packet(self, t: float) -> dict[str, Any]:
        s, d = self.settings, self.dispatcher
        targets = self._current_targets()
        last = d.last
        age = None if self.health.last_valid_s is None else t - self.health.last_valid_s
        packet: dict[str, Any] = {
            "sequence": self.hk_sequence,
            "time_s": t,
            "mode": self.mode,
            "safe": self.mode == "SAFE",
            "safe_cause": self.modes.safe_cause,
            "controller_mode": targets["mode"],
            "cold_tip_k": self.latest["cold_tip_k"],
            "setpoint_k": targets["setpoint_k"],
            "imaging_setpoint_k": s["setpoint_k"],
            "standby_setpoint_k": s["standby_setpoint_k"],
            "filtered_setpoint_k": self.latest["filtered_setpoint_k"],
            "current_a": self.latest["current_a"],
            "power_w": self.latest["power_w"],
            "stroke_m": self.latest["stroke_m"],
            "load_w": self.latest["load_w"],
            "base_load_w": s["base_load_w"],
            "controller": s["controller"],
            "kp": s["kp"],
            "ki": s["ki"],
            "filter_a": s["filter_a"],
            "open_loop_current_a": targets["open_loop_current_a"],
            "tc_accepted": d.accepted,
            "tc_rejected": d.rejected,
            "tc_sequence": d.sequence,
            "last_tc": "" if last is None else last.command,
            "last_tc_accepted": None if last is None else last.accepted,
            "tripped_checks": ",".join(self.health.tripped()),
            "time_in_band_s": self.time_in_band_s,
            "sensor_valid": self.latest["sensor_valid"],
            "sample_age_s": age,
            "samples": self.samples,
            "tm_invalid": self.tm_invalid,
            "cold_tip_high_limit_k": s["cold_tip_high_limit_k"],
            "cold_tip_low_limit_k": s["cold_tip_low_limit_k"],
            "stability_band_k": s["stability_band_k"],
            "saturation_limit_s": s["saturation_limit_s"],
            "stall_min_drop_k": s["stall_min_drop_k"],
        }
        packet["health"] = self._health_level(packet, self.health.is_stale(t))
        return packet
