"""Health monitoring: limit checks with persistence (PUS service 12, cFS limit checker).

Each check is evaluated on every telemetry sample (the sensor check also on every housekeeping tick, to catch a
silent sensor) in the modes listed in :data:`ACTIVE_MODES`. A check *trips* after ``health.<check>.persistence``
consecutive violations and then takes its ``health.<check>.action`` once (``event``: a ``LIMIT_VIOLATED`` event and
WARN; ``safe``: also SAFE, except from OFF where the drive is already off). A tripped check *recovers* after
``health.recovery_persistence`` consecutive good evaluations, or at once when it stops being monitored in the new
mode; both are reported. A sample without a valid temperature tells nothing about the temperature checks: it
advances only the sensor check.

========================= ============================================================== ====================
check                     violation                                                      monitored in
========================= ============================================================== ====================
``cold_tip_high``         cold tip > ``cold_tip_high_limit_k``                            STANDBY, IMAGING
``cold_tip_low``          cold tip < ``cold_tip_low_limit_k``                             all but OFF
``stability``             \\|cold tip − filtered set-point\\| > ``stability_band_k``; armed IMAGING
                          once the tip has been inside the band in this IMAGING period
``sensor``                sample invalid (non-finite, outside ``sensor.min_k..max_k``,   all modes
                          flagged invalid) or no valid sample for ``sensor.stale_s``
``saturation``            current command saturated continuously > ``saturation_limit_s`` STANDBY, IMAGING
``stall``                 cold tip fell less than ``stall_min_drop_k`` in a window of     COOLDOWN
                          ``health.stall.window_s`` (one evaluation per window)
``frozen``                the valid reading, inside the stability band of the filtered   STANDBY, IMAGING
                          set-point, is exactly the previous valid reading
                          (``health.frozen.enabled``; trips after ``persistence`` repeats)
``drift``                 mean over ``health.drift.window_s`` of drive current minus the STANDBY, IMAGING
                          load-line current for the reading and the load exceeds
                          ``health.drift.tolerance_a``; evaluated per current sample once
                          mode and load have been steady ``health.drift.settle_s`` and
                          the filtered set-point moves slower than
                          ``health.drift.max_setpoint_rate_k_per_s``
========================= ============================================================== ====================

``frozen``: the readout has noise (20 uV rms against a 30.5 uV ADC step, about 10 mK and 15 mK at 145 K), so a
live reading repeats the previous one with a probability of about 0.35-0.55 per sample; 30 repeats in a row by
chance is about 1e-8 (longest healthy run in ~20 000 closed-loop samples on the graph: 13). A stuck converter
repeats exactly. Without noise a settled quantised reading repeats legitimately: then ``health.frozen.enabled`` must
be false. Only a reading inside the stability band is looked at: a value stuck outside it makes the loop trip
``stability`` or ``saturation``.

``drift``: at equilibrium the drive current that holds the cold tip at temperature T with heat load Q is fixed by
the cooler (its load line, a table of the calibrated plant: ``health.drift.load_line_*``). A reading that drifts
away from the tip is held at the set-point by the loop, which moves the real tip and with it the current: the
current leaves the load line of the reading (graph recordings replayed, 24 s window: the -10 uV/s drift of
``fault_drift`` +13 mA 18 s after its onset, up to +17 mA; healthy closed loop, once settled, within +-6.5 mA in the
shipped scenarios). It is evaluated
only where that equilibrium holds: ``health.drift.settle_s`` after a mode, set-point or load change, while the
filtered set-point is (nearly) still and the reading inside the stability band (a drift fast enough to leave the
band trips ``stability`` instead).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from .dictionary import MODES
from .params import CHECKS

__all__ = ["ACTIVE_MODES", "CheckState", "HealthEvent", "HealthMonitor", "Sample", "finite_or_none"]

ACTIVE_MODES: Mapping[str, tuple[str, ...]] = {
    "cold_tip_high": ("STANDBY", "IMAGING"),
    "cold_tip_low": ("COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP", "SAFE"),
    "stability": ("IMAGING",),
    "sensor": MODES,
    "saturation": ("STANDBY", "IMAGING"),
    "stall": ("COOLDOWN",),
    "frozen": ("STANDBY", "IMAGING"),
    "drift": ("STANDBY", "IMAGING"),
}
assert set(ACTIVE_MODES) == set(CHECKS)


@dataclass(frozen=True)
class Sample:
    """One telemetry sample as the health checks see it (``None``: not reported / not valid)."""

    time_s: float
    cold_tip_k: float | None
    filtered_setpoint_k: float | None = None
    current_a: float | None = None
    saturated: bool | None = None
    has_temperature: bool = True
    """False when the sample carries no temperature at all (then neither the sensor nor the temperature checks
    are evaluated on it)."""
    load_w: float | None = None
    """Heat load on the cold tip reported by the load injector (W), ``None``: not in this sample."""


@dataclass
class CheckState:
    """Persistence state of one check."""

    name: str
    persistence: int
    action: str
    violations: int = 0
    good: int = 0
    tripped: bool = False
    trips: int = 0
    detail: str = ""


@dataclass(frozen=True)
class HealthEvent:
    """A check tripped (``kind`` ``violated``, with its ``action``) or recovered (``kind`` ``recovered``)."""

    kind: str
    check: str
    detail: str
    count: int = 0
    action: str = "event"


@dataclass
class HealthMonitor:
    """All health checks with their persistence counters; limits come in with each call (they change by TC)."""

    params: Mapping[str, Any]
    checks: dict[str, CheckState] = field(init=False)
    last_valid_s: float | None = field(default=None, init=False)
    saturated_since_s: float | None = field(default=None, init=False)
    stall_ref: tuple[float, float] | None = field(default=None, init=False)
    stability_armed: bool = field(default=False, init=False)
    last_reading_k: float | None = field(default=None, init=False)
    filtered_setpoint_k: float | None = field(default=None, init=False)
    load_w: float | None = field(default=None, init=False)
    steady_since_s: float | None = field(default=None, init=False)
    drift_window: list[tuple[float, float]] = field(default_factory=list, init=False)
    drift_since_s: float | None = field(default=None, init=False)
    drift_setpoint_k: float | None = field(default=None, init=False)
    last_filtered_setpoint: tuple[float, float] | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        p = self.params
        self.checks = {c: CheckState(c, int(p[f"health.{c}.persistence"]), str(p[f"health.{c}.action"]))
                       for c in CHECKS}
        self.recovery = int(p["health.recovery_persistence"])
        self.stale_s = float(p["sensor.stale_s"])
        self.sat_high_a = float(p["health.saturation.high_a"])
        self.sat_low_a = float(p["health.saturation.low_a"])
        self.stall_window_s = float(p["health.stall.window_s"])
        self.frozen_enabled = bool(p["health.frozen.enabled"])
        self.line_k = [float(v) for v in p["health.drift.load_line_k"]]
        self.line_a = [float(v) for v in p["health.drift.load_line_a"]]
        self.line_a_per_w = [float(v) for v in p["health.drift.load_line_a_per_w"]]
        if not len(self.line_k) == len(self.line_a) == len(self.line_a_per_w) >= 2:
            raise ConfigError("health.drift.load_line_k, _a, _a_per_w: need equal lengths of at least 2, got "
                              f"{len(self.line_k)}, {len(self.line_a)}, {len(self.line_a_per_w)}")
        if any(b <= a for a, b in itertools.pairwise(self.line_k)):
            raise ConfigError(f"health.drift.load_line_k: must increase, got {self.line_k}")
        self.drift_window_s = float(p["health.drift.window_s"])
        self.drift_tolerance_a = float(p["health.drift.tolerance_a"])
        self.drift_settle_s = float(p["health.drift.settle_s"])
        self.drift_max_rate = float(p["health.drift.max_setpoint_rate_k_per_s"])

    # -- public ---------------------------------------------------------------------------------------------------
    def tripped(self) -> list[str]:
        """Names of the tripped checks, in :data:`CHECKS` order."""
        return [c for c in CHECKS if self.checks[c].tripped]

    def summary(self, mode: str, stale: bool) -> str:
        """``STALE`` (no valid sample / stale), ``ERROR`` (SAFE or a SAFE-action check tripped), ``WARN``, ``OK``."""
        if stale:
            return "STALE"
        tripped = [self.checks[c] for c in self.tripped()]
        if mode == "SAFE" or any(c.action == "safe" for c in tripped):
            return "ERROR"
        return "WARN" if tripped else "OK"

    def is_stale(self, time_s: float) -> bool:
        """True before the first valid sample or when the last one is older than ``sensor.stale_s``."""
        return self.last_valid_s is None or time_s - self.last_valid_s > self.stale_s

    def mode_changed(self, mode: str) -> list[HealthEvent]:
        """Reset the per-mode context; checks not monitored in ``mode`` are cleared (reported if tripped)."""
        self.saturated_since_s = None
        self.stall_ref = None
        self.stability_armed = False
        self.last_reading_k = None
        self.filtered_setpoint_k = None
        self._drift_reset()
        events = []
        for name, state in self.checks.items():
            if mode not in ACTIVE_MODES[name]:
                events += self._apply(state, None, f"not monitored in {mode}")
        return events

    def rearm(self) -> None:
        """Zero every counter and clear every trip without events (``clear_safe``): a fault still present trips
        again after its persistence."""
        for state in self.checks.values():
            state.violations = state.good = 0
            state.tripped = False
            state.detail = ""

    def on_tick(self, time_s: float, mode: str) -> list[HealthEvent]:
        """Time-based evaluation without a sample: only a stale sensor (after the first valid sample)."""
        if self.last_valid_s is None or mode not in ACTIVE_MODES["sensor"]:
            return []
        age = time_s - self.last_valid_s
        if age > self.stale_s:
            return self._apply(self.checks["sensor"], True, f"no valid sample for {age:.3f} s (> {self.stale_s:g} s)")
        return []

    def on_sample(self, sample: Sample, mode: str, settings: Mapping[str, Any], setpoint_k: float) -> list[HealthEvent]:
        """Evaluate every check monitored in ``mode`` on ``sample``; ``settings`` holds the TC-set limits."""
        t, temp = sample.time_s, sample.cold_tip_k
        if sample.filtered_setpoint_k is not None:
            self.filtered_setpoint_k = sample.filtered_setpoint_k
        verdicts: dict[str, tuple[bool, str]] = {}
        if not sample.has_temperature:
            pass
        elif temp is None:
            verdicts["sensor"] = (True, "invalid temperature sample")
        else:
            self.last_valid_s = t
            verdicts["sensor"] = (False, f"valid sample {temp:.3f} K")
            hi, lo = settings["cold_tip_high_limit_k"], settings["cold_tip_low_limit_k"]
            verdicts["cold_tip_high"] = (temp > hi, f"cold tip {temp:.3f} K vs high limit {hi:g} K")
            verdicts["cold_tip_low"] = (temp < lo, f"cold tip {temp:.3f} K vs low limit {lo:g} K")
            self._stability(temp, sample, settings, setpoint_k, verdicts)
            self._stall(t, temp, settings, verdicts)
            self._frozen(temp, sample, settings, setpoint_k, verdicts)
        self._saturation(t, sample, settings, verdicts)
        self._drift(t, sample, settings, setpoint_k, verdicts)
        events: list[HealthEvent] = []
        for name, (violated, detail) in verdicts.items():
            if mode in ACTIVE_MODES[name]:
                events += self._apply(self.checks[name], violated, detail)
        return events

    # -- checks ---------------------------------------------------------------------------------------------------
    def _stability(self, temp: float, s: Sample, settings: Mapping[str, Any], setpoint_k: float,
                   out: dict[str, tuple[bool, str]]) -> None:
        ref = s.filtered_setpoint_k if s.filtered_setpoint_k is not None else setpoint_k
        band = settings["stability_band_k"]
        err = temp - ref
        inside = abs(err) <= band
        self.stability_armed = self.stability_armed or inside
        if self.stability_armed:
            out["stability"] = (not inside, f"error {err:+.3f} K vs band ±{band:g} K")

    def _stall(self, t: float, temp: float, settings: Mapping[str, Any], out: dict[str, tuple[bool, str]]) -> None:
        if self.stall_ref is None:
            self.stall_ref = (t, temp)
            return
        t0, temp0 = self.stall_ref
        if t - t0 >= self.stall_window_s:
            drop, need = temp0 - temp, settings["stall_min_drop_k"]
            out["stall"] = (drop < need, f"cold tip fell {drop:.3f} K in {t - t0:g} s (need {need:g} K)")
            self.stall_ref = (t, temp)

    def _saturation(self, t: float, s: Sample, settings: Mapping[str, Any], out: dict[str, tuple[bool, str]]) -> None:
        if s.saturated is not None:
            sat = s.saturated
        elif s.current_a is not None:
            sat = s.current_a >= self.sat_high_a or s.current_a <= self.sat_low_a
        else:
            return
        if not sat:
            self.saturated_since_s = None
            out["saturation"] = (False, "current command not saturated")
            return
        if self.saturated_since_s is None:
            self.saturated_since_s = t
        dur, limit = t - self.saturated_since_s, settings["saturation_limit_s"]
        out["saturation"] = (dur > limit, f"current command saturated for {dur:g} s (limit {limit:g} s)")

    def _frozen(self, temp: float, s: Sample, settings: Mapping[str, Any], setpoint_k: float,
                out: dict[str, tuple[bool, str]]) -> None:
        previous, self.last_reading_k = self.last_reading_k, temp
        ref = self.filtered_setpoint_k if s.filtered_setpoint_k is None else s.filtered_setpoint_k
        ref = setpoint_k if ref is None else ref
        if self.frozen_enabled and previous is not None and abs(temp - ref) <= settings["stability_band_k"]:
            out["frozen"] = (temp == previous, f"reading {temp:.4f} K (previous {previous:.4f} K)")

    def _drift_reset(self) -> None:
        """Forget the drift context: the plant is not known to be at equilibrium (mode or load changed)."""
        self.steady_since_s = None
        self.last_filtered_setpoint = None
        self._drift_restart()

    def _drift_restart(self) -> None:
        self.drift_window = []
        self.drift_since_s = None

    def load_line_current_a(self, temp_k: float, load_w: float) -> float | None:
        """Drive current (A) that holds ``temp_k`` with ``load_w`` at equilibrium; ``None`` outside the table."""
        if not self.line_k[0] <= temp_k <= self.line_k[-1]:
            return None
        return float(np.interp(temp_k, self.line_k, self.line_a) + np.interp(temp_k, self.line_k, self.line_a_per_w)
                     * load_w)

    def _drift(self, t: float, s: Sample, settings: Mapping[str, Any], setpoint_k: float,
               out: dict[str, tuple[bool, str]]) -> None:
        if (s.load_w is not None and s.load_w != self.load_w) or setpoint_k != self.drift_setpoint_k:
            self.load_w = self.load_w if s.load_w is None else s.load_w
            self.drift_setpoint_k = setpoint_k
            self._drift_reset()
        if self.steady_since_s is None:
            self.steady_since_s = t
        if s.current_a is None:
            return
        if s.filtered_setpoint_k is not None:
            prev, self.last_filtered_setpoint = self.last_filtered_setpoint, (t, s.filtered_setpoint_k)
            if prev is not None and t > prev[0] and (abs(s.filtered_setpoint_k - prev[1]) / (t - prev[0])
                                                     > self.drift_max_rate):
                self._drift_restart()
                return
        temp = self.last_reading_k
        ref = s.filtered_setpoint_k if s.filtered_setpoint_k is not None else setpoint_k
        line = None if temp is None else self.load_line_current_a(temp, self.load_w or 0.0)
        if line is None or abs(temp - ref) > settings["stability_band_k"]:
            self._drift_restart()
            return
        if self.drift_since_s is None:
            self.drift_since_s = t
        self.drift_window = [w for w in self.drift_window if w[0] > t - self.drift_window_s]
        self.drift_window.append((t, s.current_a - line))
        if t - self.steady_since_s < self.drift_settle_s or t - self.drift_since_s < self.drift_window_s:
            return
        mean = float(np.mean([r for _, r in self.drift_window]))
        out["drift"] = (abs(mean) > self.drift_tolerance_a,
                        f"drive {mean * 1e3:+.1f} mA off the load line at {self.last_reading_k:.3f} K and "
                        f"{(self.load_w or 0.0) * 1e3:.1f} mW (tolerance {self.drift_tolerance_a * 1e3:g} mA)")

    # -- persistence ----------------------------------------------------------------------------------------------
    def _apply(self, state: CheckState, violated: bool | None, detail: str) -> list[HealthEvent]:
        """Advance ``state`` by one verdict (``None``: no longer monitored)."""
        if violated is None:
            state.violations = state.good = 0
            if state.tripped:
                state.tripped = False
                return [HealthEvent("recovered", state.name, detail)]
            return []
        if violated:
            state.violations += 1
            state.good = 0
            state.detail = detail
            if not state.tripped and state.violations >= state.persistence:
                state.tripped = True
                state.trips += 1
                return [HealthEvent("violated", state.name, detail, state.violations, state.action)]
            return []
        state.violations = 0
        if state.tripped:
            state.good += 1
            if state.good >= self.recovery:
                state.tripped = False
                state.good = 0
                state.detail = ""
                return [HealthEvent("recovered", state.name, detail)]
        return []


def finite_or_none(value: Any) -> float | None:
    """``float(value)`` if it is a finite real number (not a bool), else ``None``."""
    if value.__class__ is float:  # the common case first
        return value if value - value == 0.0 else None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        out = float(value)
    except (OverflowError, ValueError, TypeError):
        return None
    return out if math.isfinite(out) else None
