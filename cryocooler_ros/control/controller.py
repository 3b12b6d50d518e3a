"""The cryocooler's temperature controller: 1-DOF / 2-DOF PI, modes, bumpless transfer, stale-sample handling."""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import Enum
from typing import Any

from ..errors import RangeError
from .gains import AntiWindup, PIGains
from .params import ControllerConfig
from .pi import PIController
from .setpoint_filter import SetpointFilter, a_from_time_constant

__all__ = ["COOLING_ACTION", "CryoController", "Mode", "Structure"]

COOLING_ACTION = -1.0
"""The sign convention, in this one place: more current, colder tip. The PI sees ``COOLING_ACTION·(r − y)``, so a
tip warmer than the reference (``y > r``) raises the current."""


class _ParsedEnum(Enum):
    @classmethod
    def parse(cls, name: Any) -> Any:
        if isinstance(name, cls):
            return name
        for member in cls:
            if member.value == name:
                return member
        raise RangeError(f"{cls.__name__.lower()} {name!r} is not one of {', '.join(m.value for m in cls)}")


class Mode(_ParsedEnum):
    """Operating mode."""

    OFF = "off"
    OPEN_LOOP = "open_loop"
    CLOSED_LOOP = "closed_loop"


class Structure(_ParsedEnum):
    """Control structure: PI on the raw set-point, or on the set-point filtered by eq 13."""

    ONE_DOF = "1dof"
    TWO_DOF = "2dof"


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RangeError(f"{name}: {value!r} is not a finite number")
    return float(value)


class CryoController:
    """Temperature controller of the cryocooler: one :meth:`update` per sample period returns the motor current.

    The PI computes in drive units; the drive maps them to amperes by ``drive_gain_a_per_unit``. The current is
    always clamped to the drive limits. Every switch of structure, gain or mode is bumpless: the integral is
    re-based so that the switch itself does not move the output. Commands that fail validation raise
    :class:`RangeError` and change nothing.

    Parameters
    ----------
    config : ControllerConfig, optional
        Defaults to ``ControllerConfig.from_params()`` (the declared defaults).
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        cfg = config if config is not None else ControllerConfig.from_params()
        cfg.check()
        self._cfg = cfg
        self._scale = cfg.drive_gain_a_per_unit
        self._pi = PIController(
            cfg.gains,
            output_min=cfg.current_min_a / self._scale,
            output_max=cfg.current_max_a / self._scale,
            antiwindup=cfg.antiwindup,
            tracking_time_s=cfg.tracking_time_s,
            action=COOLING_ACTION,
        )
        self._filter = SetpointFilter(cfg.filter_a, cfg.sample_period_s)
        self._structure = Structure.parse(cfg.structure)
        self._mode = Mode.OFF
        self._setpoint_k = self._check_setpoint(cfg.startup_setpoint_k)
        self._open_loop_a = self._clamp(cfg.startup_current_a)
        self._current_a = self._clamp(0.0)
        self._last_y: float | None = None
        self._missed = 0
        self._stale = False
        self._enter_pending = False  # entered closed loop: initialise filter and integral on the next valid sample
        self._resync_pending = False  # samples lost while closed loop: re-base the integral on the next valid one
        self._reference_k = math.nan
        mode = Mode.parse(cfg.startup_mode)
        if mode is Mode.OPEN_LOOP:
            self.set_open_loop(cfg.startup_current_a)
        elif mode is Mode.CLOSED_LOOP:
            self.set_closed_loop(cfg.startup_setpoint_k)

    @classmethod
    def from_params(cls, params: Mapping[str, Any] | None = None, **overrides: Any) -> CryoController:
        """Build from a flat parameter dict (see :class:`ControllerConfig.from_params`)."""
        return cls(ControllerConfig.from_params(params, **overrides))

    # -- helpers ------------------------------------------------------------------------------------------------
    @property
    def config(self) -> ControllerConfig:
        """The start-up configuration (run-time changes are in :meth:`state`)."""
        return self._cfg

    @property
    def sample_period_s(self) -> float:
        """The controller's sample period (s)."""
        return self._cfg.sample_period_s

    @property
    def current_a(self) -> float:
        """The last commanded motor current (A), always within the drive limits."""
        return self._current_a

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def structure(self) -> Structure:
        return self._structure

    @property
    def gains(self) -> PIGains:
        return self._pi.gains

    def _clamp(self, current_a: float) -> float:
        lo, hi = self._cfg.current_min_a, self._cfg.current_max_a
        if not math.isfinite(current_a):
            return min(max(0.0, lo), hi)
        return min(max(current_a, lo), hi)

    def _check_setpoint(self, setpoint_k: Any) -> float:
        r = _number("setpoint_k", setpoint_k)
        lo, hi = self._cfg.setpoint_min_k, self._cfg.setpoint_max_k
        if not lo <= r <= hi:
            raise RangeError(f"setpoint_k: {r:g} K is outside [{lo:g}, {hi:g}] K")
        return r

    def _valid_sample(self, measurement_k: Any) -> bool:
        if isinstance(measurement_k, bool) or not isinstance(measurement_k, (int, float)):
            return False
        return math.isfinite(measurement_k) and self._cfg.sensor_min_k <= measurement_k <= self._cfg.sensor_max_k

    def _reference(self) -> float:
        """The reference the PI would track now (no filter step)."""
        if self._structure is Structure.TWO_DOF and self._filter.output is not None:
            return self._filter.output
        return self._setpoint_k

    def _held_output(self) -> float | None:
        """Before a switch: the (clamped) output the PI would give now at the last valid sample, or None."""
        if self._mode is not Mode.CLOSED_LOOP or self._enter_pending or self._resync_pending or self._last_y is None:
            return None
        return self._pi.preview(self._last_y, self._reference())

    def _rebase(self, held: float | None) -> None:
        """After a switch: set the integral so that, at the last valid sample, the output is still ``held``."""
        if held is not None and self._last_y is not None:
            self._pi.rebase(self._last_y, self._reference(), held)

    # -- commands -----------------------------------------------------------------------------------------------
    def set_off(self) -> None:
        """Mode off: zero current (clamped to the drive limits)."""
        self._mode = Mode.OFF
        self._current_a = self._clamp(0.0)

    def set_open_loop(self, current_a: float | None = None) -> None:
        """Mode open loop at ``current_a`` (A, within the drive limits); None holds the present current."""
        if current_a is None:
            value = self._current_a
        else:
            value = _number("current_a", current_a)
            lo, hi = self._cfg.current_min_a, self._cfg.current_max_a
            if not lo <= value <= hi:
                raise RangeError(f"current_a: {value:g} A is outside the drive limits [{lo:g}, {hi:g}] A")
        self._mode = Mode.OPEN_LOOP
        self._open_loop_a = value
        self._current_a = self._clamp(value)

    def set_closed_loop(self, setpoint_k: float | None = None) -> None:
        """Mode closed loop at ``setpoint_k`` (K; None keeps the present set-point).

        On entry the set-point filter starts from the measured temperature and the integral is set so that the
        current continues from its present value (both on the next valid sample).
        """
        r = self._setpoint_k if setpoint_k is None else self._check_setpoint(setpoint_k)
        self._setpoint_k = r
        if self._mode is not Mode.CLOSED_LOOP:
            self._mode = Mode.CLOSED_LOOP
            self._enter_pending = True

    def set_setpoint(self, setpoint_k: float) -> None:
        """New set-point (K). In 1-DOF a step here steps the P term (that is the structure's behaviour)."""
        self._setpoint_k = self._check_setpoint(setpoint_k)

    def set_structure(self, structure: Structure | str) -> None:
        """Switch 1-DOF ↔ 2-DOF bumplessly. Entering 2-DOF, the filter starts at the reference in use."""
        new = Structure.parse(structure)
        if new is self._structure:
            return
        held = self._held_output()
        if new is Structure.TWO_DOF:
            self._filter.reset(self._reference())
        self._structure = new
        self._rebase(held)

    def set_gains(self, kp: float | None = None, ki: float | None = None) -> None:
        """Change Kp and/or Ki (validated together first), bumplessly."""
        old = self._pi.gains
        new = PIGains(old.kp if kp is None else kp, old.ki if ki is None else ki).validate()
        held = self._held_output()
        self._pi.set_gains(new)
        self._rebase(held)

    def set_filter_a(self, a: float) -> None:
        """Change the set-point filter coefficient ``a`` (the filtered set-point keeps its value)."""
        self._filter.set_a(a)

    def set_filter_time_constant(self, time_constant_s: float) -> None:
        """Change the set-point filter by its time constant (s) instead of ``a``."""
        self._filter.set_a(a_from_time_constant(time_constant_s, self._cfg.sample_period_s))

    def set_antiwindup(self, strategy: AntiWindup | str, tracking_time_s: float | None = None) -> None:
        """Change the anti-windup strategy (and optionally the tracking time constant, s)."""
        self._pi.set_antiwindup(strategy, tracking_time_s)

    # -- the loop -----------------------------------------------------------------------------------------------
    def update(self, measurement_k: float | None, dt_s: float | None = None) -> float:
        """One sample period: take the sensor temperature (K; None or an invalid value = no valid sample) and
        return the motor current command (A), always within the drive limits.

        ``dt_s`` defaults to the sample period; 0 returns the last command; negative or non-finite raises.
        """
        dt = self._cfg.sample_period_s if dt_s is None else _number("dt_s", dt_s)
        if dt < 0:
            raise RangeError(f"dt_s: {dt:g} s is negative")
        if dt == 0:
            return self._current_a
        valid = self._valid_sample(measurement_k)
        if valid:
            y = float(measurement_k)  # type: ignore[arg-type]
            self._last_y = y
            self._missed = 0
        else:
            self._missed += 1
        self._stale = self._missed >= self._cfg.stale_periods

        if self._mode is Mode.OFF:
            current = 0.0
        elif self._mode is Mode.OPEN_LOOP:
            current = self._open_loop_a
        elif not valid:
            self._resync_pending = True
            if self._stale and self._cfg.stale_action == "reduce":
                current = min(self._current_a, self._cfg.stale_reduced_current_a)
            else:
                current = self._current_a
        else:
            current = self._closed_loop_step(y, dt)
        self._current_a = self._clamp(current)
        return self._current_a

    def _closed_loop_step(self, y: float, dt: float) -> float:
        if self._enter_pending:
            self._filter.reset(y)
        ref = self._filter.update(self._setpoint_k, dt) if self._structure is Structure.TWO_DOF else self._setpoint_k
        if self._enter_pending or self._resync_pending:
            self._pi.rebase(y, ref, self._current_a / self._scale)
            self._enter_pending = self._resync_pending = False
        self._reference_k = ref
        return self._pi.update(y, ref, dt) * self._scale

    # -- telemetry ----------------------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Internal state for telemetry.

        ``error_k`` is reference − measurement (K; the reference is the filtered set-point in 2-DOF); ``p_term``
        and ``i_term`` are the PI terms in amperes (their sum is the unclamped current); ``filter_a`` is the
        set-point filter coefficient. Unknown values are NaN.
        """
        closed = self._mode is Mode.CLOSED_LOOP and not self._enter_pending
        gains = self._pi.gains
        filt = self._filter.output
        return {
            "mode": self._mode.value,
            "structure": self._structure.value,
            "setpoint_k": self._setpoint_k,
            "filtered_setpoint_k": self._reference_k if closed else (math.nan if filt is None else filt),
            "measurement_k": math.nan if self._last_y is None else self._last_y,
            "error_k": COOLING_ACTION * self._pi.error if closed else math.nan,
            "p_term": self._pi.p_term * self._scale if closed else 0.0,
            "i_term": self._pi.i_term * self._scale if closed else 0.0,
            "current_a": self._current_a,
            "saturated": bool(closed and self._pi.saturated),
            "antiwindup_active": bool(closed and self._pi.antiwindup_active),
            "antiwindup": self._pi.antiwindup.value,
            "stale": self._stale,
            "missed_samples": self._missed,
            "kp": gains.kp,
            "ki": gains.ki,
            "filter_a": self._filter.a,
        }
