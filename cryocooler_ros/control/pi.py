"""Discrete PI law with output limits, anti-windup and a stored integral (bumpless gain changes)."""

from __future__ import annotations

import math

from ..errors import RangeError
from .gains import AntiWindup, PIGains

__all__ = ["PIController"]


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RangeError(f"{name}: {value!r} is not a finite number")
    return float(value)


class PIController:
    """``u = Kp·e + I``, ``I ← I + Ki·e·dt`` (+ anti-windup), ``u`` clamped to ``[output_min, output_max]``.

    The integral is stored as ``I = ∫ Ki·e dt`` (in output units), so a change of Ki never moves the output, and
    :meth:`set_gains` re-bases ``I`` so that a change of Kp does not either. The output of a sample is computed from
    the integral accumulated so far, then the integral is advanced ("clamp, then integrate").

    Parameters
    ----------
    gains : PIGains
        Kp (output units per K) and Ki (output units per K·s).
    output_min, output_max : float
        Output limits (output units), ``output_min < output_max``.
    antiwindup : AntiWindup or str
        Strategy while saturated; default back-calculation.
    tracking_time_s : float
        Back-calculation tracking time constant Tt (s, > 0); ignored by the other strategies.
    action : float
        +1 or −1: the error is ``action·(setpoint − measurement)``. The cryocooler's sign lives in
        :data:`cryocooler_ros.control.controller.COOLING_ACTION`, not here.
    """

    def __init__(
        self,
        gains: PIGains,
        *,
        output_min: float,
        output_max: float,
        antiwindup: AntiWindup | str = AntiWindup.BACK_CALCULATION,
        tracking_time_s: float = 10.0,
        action: float = 1.0,
    ) -> None:
        self._gains = gains.validate()
        lo, hi = _finite("output_min", output_min), _finite("output_max", output_max)
        if not lo < hi:
            raise RangeError(f"output limits: need output_min < output_max, got [{lo:g}, {hi:g}]")
        if action not in (1.0, -1.0):
            raise RangeError(f"action: {action!r} is not +1 or -1")
        self._lo, self._hi = lo, hi
        self._antiwindup = AntiWindup.parse(antiwindup)
        self._tt = self._check_tt(tracking_time_s)
        self._action = float(action)
        self._integral = 0.0
        self._error = 0.0
        self._p = 0.0
        self._i_used = 0.0
        self._output = min(max(0.0, lo), hi)
        self._saturated = False
        self._aw_active = False

    @staticmethod
    def _check_tt(tracking_time_s: float) -> float:
        tt = _finite("tracking_time_s", tracking_time_s)
        if tt <= 0:
            raise RangeError(f"tracking_time_s: {tt!r} is outside (0, inf) s")
        return tt

    # -- configuration ------------------------------------------------------------------------------------------
    @property
    def gains(self) -> PIGains:
        """The gains in use."""
        return self._gains

    def set_gains(self, gains: PIGains) -> None:
        """Swap the gains atomically (validated first; on failure the old ones stay) without moving the output.

        The integral is re-based by ``(Kp_old − Kp_new)·e_last`` so that ``Kp·e + I`` is unchanged for the last
        error; Ki changes are bumpless by construction.
        """
        gains = gains.validate()
        self._integral += (self._gains.kp - gains.kp) * self._error
        self._gains = gains

    @property
    def antiwindup(self) -> AntiWindup:
        """Anti-windup strategy in use."""
        return self._antiwindup

    def set_antiwindup(self, strategy: AntiWindup | str, tracking_time_s: float | None = None) -> None:
        """Change the anti-windup strategy (and optionally Tt); checked before anything changes."""
        parsed = AntiWindup.parse(strategy)
        tt = self._tt if tracking_time_s is None else self._check_tt(tracking_time_s)
        self._antiwindup, self._tt = parsed, tt

    @property
    def limits(self) -> tuple[float, float]:
        """``(output_min, output_max)``."""
        return self._lo, self._hi

    # -- state --------------------------------------------------------------------------------------------------
    @property
    def integral(self) -> float:
        """Stored integral term I (output units)."""
        return self._integral

    @property
    def i_term(self) -> float:
        """Integral term used in the last output (output units); ``p_term + i_term`` is the unclamped output."""
        return self._i_used

    @property
    def p_term(self) -> float:
        """Proportional term of the last update (output units)."""
        return self._p

    @property
    def error(self) -> float:
        """Last error ``action·(setpoint − measurement)`` (K)."""
        return self._error

    @property
    def output(self) -> float:
        """Last (clamped) output."""
        return self._output

    @property
    def saturated(self) -> bool:
        """True if the last unclamped output was outside the limits."""
        return self._saturated

    @property
    def antiwindup_active(self) -> bool:
        """True if anti-windup changed the integration in the last update."""
        return self._aw_active

    def reset(self, integral: float = 0.0) -> None:
        """Clear the state; the integral starts at ``integral``."""
        self._integral = _finite("integral", integral)
        self._error = self._p = 0.0
        self._i_used = self._integral
        self._output = min(max(integral, self._lo), self._hi)
        self._saturated = self._aw_active = False

    def preview(self, measurement_k: float, setpoint_k: float) -> float:
        """The clamped output an update with these inputs would give now (state unchanged)."""
        y, r = _finite("measurement_k", measurement_k), _finite("setpoint_k", setpoint_k)
        return min(max(self._gains.kp * self._action * (r - y) + self._integral, self._lo), self._hi)

    def rebase(self, measurement_k: float, setpoint_k: float, output: float) -> None:
        """Bumpless transfer: set I so that the next update with these inputs yields ``output`` (clamped)."""
        y, r, u = _finite("measurement_k", measurement_k), _finite("setpoint_k", setpoint_k), _finite("output", output)
        u = min(max(u, self._lo), self._hi)
        e = self._action * (r - y)
        self._error, self._p = e, self._gains.kp * e
        self._integral = self._i_used = u - self._p
        self._output = u
        self._saturated = self._aw_active = False

    # -- the law ------------------------------------------------------------------------------------------------
    def update(self, measurement_k: float, setpoint_k: float, dt_s: float) -> float:
        """One sample: return the clamped output, then advance the integral over ``dt_s``.

        ``dt_s == 0`` returns the last output unchanged; a negative or non-finite ``dt_s`` and a non-finite
        measurement or set-point raise :class:`RangeError` and leave the state untouched.
        """
        y = _finite("measurement_k", measurement_k)
        r = _finite("setpoint_k", setpoint_k)
        dt = _finite("dt_s", dt_s)
        if dt < 0:
            raise RangeError(f"dt_s: {dt!r} is negative; allowed [0, inf) s")
        if dt == 0:
            return self._output
        kp, ki = self._gains.kp, self._gains.ki
        e = self._action * (r - y)
        p = kp * e
        v = p + self._integral
        u = min(max(v, self._lo), self._hi)
        saturated = u != v
        di = ki * e * dt
        active = False
        if saturated and self._antiwindup is AntiWindup.BACK_CALCULATION:
            di += min(dt / self._tt, 1.0) * (u - v)
            active = True
        elif saturated and self._antiwindup is AntiWindup.CONDITIONAL and e * (v - u) > 0:
            di = 0.0
            active = True
        integral = self._integral + di
        if not (math.isfinite(integral) and math.isfinite(p)):
            raise RangeError(f"PI overflow for measurement {y!r} K, set-point {r!r} K")
        self._i_used = self._integral
        self._integral = integral
        self._error, self._p, self._output = e, p, u
        self._saturated, self._aw_active = saturated, active
        return u
