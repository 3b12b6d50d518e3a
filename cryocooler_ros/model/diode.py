"""DT-670-type silicon diode sensor: curve, excitation, noise, ADC quantisation, and the read-back conversion.

The voltage-temperature curve is the cubic Hermite interpolant of the published DT-670 points *with their published
slopes* (``config/dt670_curve.csv``: temperature, voltage at 10 uA, dV/dT). Between 4.2 K and 77.35 K the published
slopes violate the Fritsch-Carlson monotonicity bound, so there the steeper end's slope (the 4.2 K one) is
reduced just enough for a monotone segment; every other published slope, in particular all of 77-300 K where the
cooler operates, is used unchanged. The reported temperature is the (noisy, quantised) diode voltage
converted back through the same curve, as the readout electronics do. A voltage outside the curve's range gives
``valid=False`` and ``temperature_k = nan`` (never an exception): that is how an open or shorted diode looks.
The excitation current scales the ideal voltage only through the parameter check: the curve is defined at 10 uA and
a different excitation is refused (the DT-670 curve is not valid for it).
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import config_path
from ..errors import ConfigError, RangeError
from .params import PlantParams

__all__ = ["DiodeCurve", "DiodeSensor", "SensorReading", "load_curve"]

_CURVE_EXCITATION_A = 1.0e-5
_GRID_POINTS = 4001
_NEWTON_STEPS = 3
_FC_BOUND = 3.0  # Fritsch-Carlson: a^2 + b^2 <= 9 keeps a cubic Hermite segment monotone
_FC_MARGIN = 0.999


def load_curve(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read ``temperature_k, voltage_v, dvdt_mv_per_k`` rows (``#`` comments allowed); returns T, V, dV/dT (V/K)."""
    try:
        with open(path, encoding="utf-8") as fh:
            rows = [r for r in csv.reader(line for line in fh if line.strip() and not line.startswith("#"))]
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read diode curve: {exc.strerror}") from None
    if not rows or rows[0][:3] != ["temperature_k", "voltage_v", "dvdt_mv_per_k"]:
        raise ConfigError(f"{path}: expected header temperature_k,voltage_v,dvdt_mv_per_k")
    try:
        data = np.array([[float(c) for c in r[:3]] for r in rows[1:]])
    except ValueError as exc:
        raise ConfigError(f"{path}: bad number in diode curve: {exc}") from None
    if data.shape[0] < 2 or np.any(np.diff(data[:, 0]) <= 0) or np.any(np.diff(data[:, 1]) >= 0):
        raise ConfigError(f"{path}: the curve needs >= 2 points, increasing T and decreasing V")
    return data[:, 0], data[:, 1], data[:, 2] * 1e-3


class _PiecewiseCubic:
    """A piecewise polynomial in scipy's ``PPoly`` form (``c[k, i]`` multiplies ``(t - x_i)^(K-1-k)``), evaluated as
    ``PPoly`` does (interval ``x_i <= t < x_{i+1}``, the end ones extended; powers accumulated, not Horner), so its
    values are scipy's bit for bit; without importing scipy.interpolate (about 0.4 s of the plant node's start)."""

    def __init__(self, x: np.ndarray, c: np.ndarray) -> None:
        self.x, self.c = x, c

    @classmethod
    def hermite(cls, x: np.ndarray, y: np.ndarray, dydx: np.ndarray) -> _PiecewiseCubic:
        """The cubic Hermite interpolant of values ``y`` and slopes ``dydx`` at knots ``x`` (as
        ``scipy.interpolate.CubicHermiteSpline`` builds it)."""
        dx = np.diff(x)
        slope = np.diff(y) / dx
        t = (dydx[:-1] + dydx[1:] - 2 * slope) / dx
        c = np.empty((4, len(x) - 1))
        c[0] = t / dx
        c[1] = (slope - dydx[:-1]) / dx - t
        c[2] = dydx[:-1]
        c[3] = y[:-1]
        return cls(x, c)

    def derivative(self) -> _PiecewiseCubic:
        k = self.c.shape[0]
        return _PiecewiseCubic(self.x, self.c[:-1] * np.arange(k - 1, 0, -1, dtype=float)[:, None])

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.x, t, side="right") - 1, 0, len(self.x) - 2)
        s = t - self.x[i]
        res = np.zeros_like(s)
        z = np.ones_like(s)
        k = self.c.shape[0]
        for kp in range(k):
            res = res + self.c[k - kp - 1, i] * z
            if kp < k - 1:
                z = z * s
        return res


class DiodeCurve:
    """Monotone cubic Hermite V(T) with an exact inverse T(V) (grid + Newton)."""

    def __init__(self, t_k: np.ndarray, v_v: np.ndarray, dvdt_v_per_k: np.ndarray) -> None:
        slopes = np.array(dvdt_v_per_k, dtype=float)
        secant = np.diff(v_v) / np.diff(t_k)
        for i, s in enumerate(secant):  # Fritsch-Carlson limiting only where the cubic would not be monotone
            a, b = slopes[i] / s, slopes[i + 1] / s
            if a * a + b * b > _FC_BOUND**2:  # shrink the steeper end only, keep the other published slope
                if a >= b and b < _FC_BOUND:
                    slopes[i] = _FC_MARGIN * math.sqrt(_FC_BOUND**2 - b * b) * s
                elif b > a and a < _FC_BOUND:
                    slopes[i + 1] = _FC_MARGIN * math.sqrt(_FC_BOUND**2 - a * a) * s
                else:
                    tau = _FC_MARGIN * _FC_BOUND / math.hypot(a, b)
                    slopes[i], slopes[i + 1] = tau * a * s, tau * b * s
        self.t_min_k, self.t_max_k = float(t_k[0]), float(t_k[-1])
        self.slopes_v_per_k = slopes  # the published slopes after the monotonicity limiting
        self._spline = _PiecewiseCubic.hermite(np.asarray(t_k, dtype=float), np.asarray(v_v, dtype=float), slopes)
        self._dspline = self._spline.derivative()
        grid_t = np.linspace(self.t_min_k, self.t_max_k, _GRID_POINTS)
        grid_v = self._spline(grid_t)
        if np.any(np.diff(grid_v) >= 0):
            raise ConfigError("diode curve is not strictly decreasing after slope limiting")
        self._grid_t, self._grid_v = grid_t[::-1], grid_v[::-1]  # increasing voltage for np.interp
        self.v_min_v, self.v_max_v = float(grid_v[-1]), float(grid_v[0])
        # scalar fast path (:meth:`_value`, :meth:`_slope`, :meth:`_interp`): the same numbers as scipy / numpy
        self._knots: list[float] = self._spline.x.tolist()
        self._last_interval = len(self._knots) - 2
        self._coef: list[tuple[float, ...]] = [tuple(col) for col in self._spline.c.T.tolist()]
        self._dcoef: list[tuple[float, ...]] = [tuple(col) for col in self._dspline.c.T.tolist()]
        self._grid_v_list: list[float] = self._grid_v.tolist()
        self._grid_t_list: list[float] = self._grid_t.tolist()

    def _interval(self, t: float) -> int:
        """scipy's ``PPoly`` interval for ``t`` in ``[x_0, x_n]``: ``x_i <= t < x_{i+1}``, the last one at ``x_n``."""
        i = bisect.bisect_right(self._knots, t) - 1
        return i if i < self._last_interval else self._last_interval

    def _value(self, t: float) -> float:
        """``self._spline(t)`` for a float ``t`` in the curve range, bit for bit: scipy's ``PPoly`` sums
        ``c[K-1-k] s^k`` over ``k`` with the powers of ``s = t - x_i`` accumulated (not Horner)."""
        i = self._interval(t)
        c0, c1, c2, c3 = self._coef[i]
        s = t - self._knots[i]
        s2 = s * s
        return c3 + c2 * s + c1 * s2 + c0 * (s2 * s)

    def _slope(self, t: float) -> float:
        """``self._dspline(t)`` for a float ``t`` (scipy's extrapolation outside the range, nan for nan)."""
        knots = self._knots
        if t < knots[0]:
            i = 0
        elif t >= knots[-1]:
            i = self._last_interval
        elif knots[0] <= t:
            i = bisect.bisect_right(knots, t) - 1
        else:  # nan
            return math.nan
        c0, c1, c2 = self._dcoef[i]
        s = t - knots[i]
        return c2 + c1 * s + c0 * (s * s)

    def _interp(self, v_v: float) -> float:
        """``np.interp(v_v, grid_v, grid_t)`` for a float inside the grid (numpy's formula and interval choice)."""
        xp, fp = self._grid_v_list, self._grid_t_list
        j = bisect.bisect_right(xp, v_v) - 1
        if j >= len(xp) - 1 or xp[j] == v_v:
            return fp[j]
        slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
        return slope * (v_v - xp[j]) + fp[j]

    def voltage(self, t_k: float | np.ndarray) -> float | np.ndarray:
        """Diode voltage (V) at 10 uA for temperature(s) in the curve range (RangeError outside)."""
        if isinstance(t_k, (float, int)):  # scalar fast path
            t = float(t_k)
            if not (math.isfinite(t) and self.t_min_k <= t <= self.t_max_k):
                raise RangeError(f"temperature_k: {t_k!r} is outside the diode curve [{self.t_min_k:g}, "
                                 f"{self.t_max_k:g}] K")
            return self._value(t)
        t = np.asarray(t_k, dtype=float)
        if not np.all(np.isfinite(t)) or np.any(t < self.t_min_k) or np.any(t > self.t_max_k):
            raise RangeError(f"temperature_k: {t_k!r} is outside the diode curve [{self.t_min_k:g}, "
                             f"{self.t_max_k:g}] K")
        v = self._spline(t)
        return float(v) if v.ndim == 0 else v

    def temperature(self, v_v: float) -> float:
        """Temperature (K) for a voltage; ``nan`` if the voltage is non-finite or outside the curve."""
        if not math.isfinite(v_v) or v_v < self.v_min_v or v_v > self.v_max_v:
            return math.nan
        v_v = float(v_v)
        t = self._interp(v_v)
        t_min, t_max = self.t_min_k, self.t_max_k
        knots, coef, dcoef, last = self._knots, self._coef, self._dcoef, self._last_interval
        for _ in range(_NEWTON_STEPS):  # t - (V(t) - v) / V'(t) with V, V' as in _value, _slope (t stays in range)
            i = bisect.bisect_right(knots, t) - 1
            if i > last:
                i = last
            c0, c1, c2, c3 = coef[i]
            d0, d1, d2 = dcoef[i]
            s = t - knots[i]
            s2 = s * s
            t = min(max(t - ((c3 + c2 * s + c1 * s2 + c0 * (s2 * s)) - v_v) / (d2 + d1 * s + d0 * s2), t_min), t_max)
        return t

    def sensitivity_v_per_k(self, t_k: float) -> float:
        """dV/dT (V/K) of the interpolant."""
        if isinstance(t_k, (float, int)):
            return self._slope(float(t_k))
        return float(self._dspline(t_k))


@dataclass(frozen=True)
class SensorReading:
    """One diode reading: measured voltage (V), reported temperature (K; nan if invalid), validity."""

    voltage_v: float
    temperature_k: float
    valid: bool


class DiodeSensor:
    """The diode with its readout: ``read(true_k)`` adds voltage noise (seeded), quantises, converts back.

    Parameters come from :class:`PlantParams` (``sensor.*``); ``curve_path`` overrides ``sensor.curve_file``.
    """

    def __init__(self, params: PlantParams, curve_path: str | os.PathLike[str] | None = None) -> None:
        if not math.isclose(params.sensor__excitation_a, _CURVE_EXCITATION_A, rel_tol=1e-6):
            raise ConfigError(f"sensor.excitation_a: the DT-670 curve is defined at {_CURVE_EXCITATION_A:g} A, "
                              f"got {params.sensor__excitation_a:g} A")
        path = Path(curve_path) if curve_path is not None else config_path(params.sensor__curve_file)
        self.curve = DiodeCurve(*load_curve(path))
        self.params = params
        self.noise_enabled = params.sensor__noise_enabled
        self._rng = np.random.default_rng(params.sensor__seed)
        bits = params.sensor__adc_bits
        self.lsb_v = params.sensor__adc_full_scale_v / (2**bits) if bits > 0 else 0.0

    def temperature_to_voltage(self, t_k: float) -> float:
        """Ideal diode voltage (V) at ``t_k`` (RangeError outside the curve)."""
        return float(self.curve.voltage(t_k))

    def voltage_to_temperature(self, v_v: float) -> float:
        """Temperature (K) for a diode voltage through the curve; nan outside the curve."""
        return self.curve.temperature(float(v_v))

    def measure_voltage(self, true_k: float) -> float:
        """The voltage the ADC reports for a true mount temperature: curve + noise, quantised, clipped to range.

        A temperature outside the curve (or non-finite) gives a voltage outside it (open-circuit-like).
        """
        if not math.isfinite(true_k) or not self.curve.t_min_k <= true_k <= self.curve.t_max_k:
            v = self.params.sensor__adc_full_scale_v if not (math.isfinite(true_k) and true_k > 0) else (
                0.0 if true_k > self.curve.t_max_k else self.params.sensor__adc_full_scale_v)
            return float(v)
        v = self.curve._value(float(true_k))  # = temperature_to_voltage(true_k), in range (checked above)
        if self.noise_enabled and self.params.sensor__noise_rms_v > 0.0:
            v += float(self._rng.normal(0.0, self.params.sensor__noise_rms_v))
        if self.lsb_v > 0.0:
            v = round(v / self.lsb_v) * self.lsb_v
        return min(max(v, 0.0), self.params.sensor__adc_full_scale_v)

    def read(self, true_k: float) -> SensorReading:
        """Read the diode at true temperature ``true_k`` (K); invalid readings have ``temperature_k = nan``."""
        return self.convert(self.measure_voltage(true_k))

    def convert(self, voltage_v: float) -> SensorReading:
        """Convert a (possibly faulty) voltage to a reading; never raises."""
        try:
            v = float(voltage_v)
        except (TypeError, ValueError):
            return SensorReading(math.nan, math.nan, False)
        t = self.curve.temperature(v)
        return SensorReading(v, t, math.isfinite(t))
