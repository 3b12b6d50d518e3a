"""The 2-DOF set-point filter of paper eq 13: ``y[n] = a·y[n−1] + (1 − a)·x[n]`` (discrete eq 11)."""

from __future__ import annotations

import math

from ..errors import RangeError

__all__ = ["SetpointFilter", "a_from_time_constant", "time_constant_from_a"]


def a_from_time_constant(time_constant_s: float, sample_period_s: float) -> float:
    """Filter coefficient ``a = exp(−Ts/τf)`` for time constant ``τf`` (s) at sample period ``Ts`` (s)."""
    if not (math.isfinite(time_constant_s) and time_constant_s > 0):
        raise RangeError(f"filter time constant: {time_constant_s!r} is outside (0, inf) s")
    if not (math.isfinite(sample_period_s) and sample_period_s > 0):
        raise RangeError(f"sample period: {sample_period_s!r} is outside (0, inf) s")
    return math.exp(-sample_period_s / time_constant_s)


def time_constant_from_a(a: float, sample_period_s: float) -> float:
    """Equivalent time constant ``τf = −Ts/ln(a)`` (s); 0 for ``a = 0`` (no filtering). a = 0.98 gives 49.5·Ts."""
    _check_a(a)
    return 0.0 if a == 0 else -sample_period_s / math.log(a)


def _check_a(a: float) -> float:
    if isinstance(a, bool) or not isinstance(a, (int, float)) or not (math.isfinite(a) and 0.0 <= a < 1.0):
        raise RangeError(f"filter_a: {a!r} is outside [0, 1)")
    return float(a)


class SetpointFilter:
    """First-order recursive set-point filter, one step per controller sample.

    Parameters
    ----------
    a : float
        Filter coefficient in [0, 1) (paper: 0.98). 0 passes the set-point through.
    sample_period_s : float
        The sample period ``a`` refers to (s). A step of a different ``dt_s`` uses ``a**(dt_s/Ts)``, the same
        time constant.
    """

    def __init__(self, a: float, sample_period_s: float) -> None:
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise RangeError(f"sample period: {sample_period_s!r} is outside (0, inf) s")
        self._a = _check_a(a)
        self._ts = float(sample_period_s)
        self._y: float | None = None

    @classmethod
    def from_time_constant(cls, time_constant_s: float, sample_period_s: float) -> SetpointFilter:
        """A filter with time constant ``τf`` (s) instead of ``a``."""
        return cls(a_from_time_constant(time_constant_s, sample_period_s), sample_period_s)

    @property
    def a(self) -> float:
        """Filter coefficient per sample period."""
        return self._a

    def set_a(self, a: float) -> None:
        """Change ``a``; the output keeps its value (no bump)."""
        self._a = _check_a(a)

    @property
    def time_constant_s(self) -> float:
        """Equivalent time constant (s)."""
        return time_constant_from_a(self._a, self._ts)

    @property
    def output(self) -> float | None:
        """Filtered set-point (K), or None before the first reset/update."""
        return self._y

    def reset(self, value_k: float) -> None:
        """Start the filter at ``value_k`` (e.g. the measured temperature on entering closed loop)."""
        if not math.isfinite(value_k):
            raise RangeError(f"set-point filter reset value: {value_k!r} is not finite")
        self._y = float(value_k)

    def update(self, setpoint_k: float, dt_s: float | None = None) -> float:
        """Advance one sample with input ``setpoint_k`` and return the filtered set-point (K).

        An uninitialised filter starts at ``setpoint_k``. ``dt_s`` defaults to the sample period; 0 holds.
        """
        if not math.isfinite(setpoint_k):
            raise RangeError(f"setpoint_k: {setpoint_k!r} is not finite")
        dt = self._ts if dt_s is None else dt_s
        if not (math.isfinite(dt) and dt >= 0):
            raise RangeError(f"dt_s: {dt!r} is outside [0, inf) s")
        if self._y is None:
            self._y = float(setpoint_k)
            return self._y
        a = self._a if dt == self._ts else self._a ** (dt / self._ts)
        self._y = a * self._y + (1.0 - a) * setpoint_k
        return self._y
