"""Step-response metrics of sampled responses (like python-control's ``step_info``), for responses that start
from an offset: set-point responses (peak time, overshoot in K, settling time) and disturbance responses (peak
deviation, time of peak, time back inside the band).

Times are measured from the event time ``t0_s``; settling is "the first sample after the last one outside the
band" (as python-control does it), NaN if the last sample is still outside.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..errors import RangeError

__all__ = ["disturbance_info", "step_info"]


def _prepare(t_s: ArrayLike, y: ArrayLike, t0_s: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise RangeError(f"time and response must be 1-D arrays of equal length >= 2, got {t.shape} and {v.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise RangeError("time and response must be finite")
    if np.any(np.diff(t) <= 0):
        raise RangeError("time must be strictly increasing")
    t0 = float(t[0]) if t0_s is None else float(t0_s)
    keep = t >= t0
    if np.count_nonzero(keep) < 2:
        raise RangeError(f"fewer than 2 samples at or after t0_s = {t0:g} s")
    return t[keep], v[keep], t0


def _settling(t: np.ndarray, outside: np.ndarray, t0: float) -> float:
    """Time (from t0) of the first sample after the last one outside the band; NaN if never back inside."""
    if outside[-1]:
        return math.nan
    idx = np.flatnonzero(outside)
    return 0.0 if idx.size == 0 else float(t[idx[-1] + 1] - t0)


def step_info(
    t_s: ArrayLike,
    y: ArrayLike,
    *,
    t0_s: float | None = None,
    initial: float | None = None,
    final: float | None = None,
    settling_band: float = 0.02,
    band_k: float | None = None,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    resolution_k: float = 0.0,
) -> dict[str, float]:
    """Metrics of a set-point step response that starts from an offset; steps up or down alike.

    Parameters
    ----------
    t_s, y : array_like
        Sample times (s, increasing) and response (K).
    t0_s : float, optional
        Time of the step (s); samples before it are ignored. Default: the first sample.
    initial : float, optional
        Value before the step (K). Default: the response at ``t0_s``.
    final : float, optional
        Value the response should settle to (K), e.g. the new set-point. Default: the last sample.
    settling_band : float
        Settling band as a fraction of the step size (default 2 %); ignored if ``band_k`` is given.
    band_k : float, optional
        Settling band half-width in kelvin.
    rise_limits : (float, float)
        Fractions of the step for the rise time (default 10 % to 90 %).
    resolution_k : float
        The peak is the first sample within this distance of the extreme value (K); 0 = the extreme itself.

    Returns
    -------
    dict
        ``peak_time_s`` (time of the extreme in the step direction), ``peak_k`` (its value), ``overshoot_k``
        (beyond ``final``, ≥ 0), ``overshoot_pct`` (of the step), ``settling_time_s`` (NaN if not settled),
        ``rise_time_s`` (NaN if not reached), ``band_k``, ``initial_k``, ``final_k``, ``step_k``.
    """
    t, v, t0 = _prepare(t_s, y, t0_s)
    y0 = float(v[0]) if initial is None else float(initial)
    yf = float(v[-1]) if final is None else float(final)
    step = yf - y0
    if step == 0 or not math.isfinite(step):
        raise RangeError(f"step size {step!r} K: initial and final values must differ and be finite")
    sign = 1.0 if step > 0 else -1.0
    band = settling_band * abs(step) if band_k is None else float(band_k)
    if not (math.isfinite(band) and band > 0):
        raise RangeError(f"settling band {band!r} K must be positive")
    toward = sign * v  # larger = further in the step direction
    ipk = int(np.flatnonzero(toward >= toward.max() - resolution_k)[0])
    overshoot = max(0.0, float(sign * (v.max() if sign > 0 else v.min()) - sign * yf))
    lo, hi = rise_limits
    frac = sign * (v - y0) / abs(step)
    i_lo, i_hi = np.flatnonzero(frac >= lo), np.flatnonzero(frac >= hi)
    rise = float(t[i_hi[0]] - t[i_lo[0]]) if i_lo.size and i_hi.size else math.nan
    return {
        "peak_time_s": float(t[ipk] - t0),
        "peak_k": float(v[ipk]),
        "overshoot_k": overshoot,
        "overshoot_pct": 100.0 * overshoot / abs(step),
        "settling_time_s": _settling(t, np.abs(v - yf) > band, t0),
        "rise_time_s": rise,
        "band_k": band,
        "initial_k": y0,
        "final_k": yf,
        "step_k": step,
    }


def disturbance_info(
    t_s: ArrayLike,
    y: ArrayLike,
    *,
    band_k: float,
    t0_s: float | None = None,
    reference: float | None = None,
) -> dict[str, float]:
    """Metrics of a disturbance response (e.g. a load pulse at ``t0_s``) around ``reference``.

    Parameters
    ----------
    t_s, y : array_like
        Sample times (s) and response (K).
    band_k : float
        Band half-width (K) around the reference that counts as "back".
    t0_s : float, optional
        Time of the disturbance (s); default the first sample.
    reference : float, optional
        Undisturbed value (K), e.g. the set-point; default the response at ``t0_s``.

    Returns
    -------
    dict
        ``peak_k`` (largest absolute deviation), ``peak_deviation_k`` (signed), ``peak_time_s``, ``settling_time_s``
        (back inside the band for good; NaN if not), ``return_time_s`` (first time back inside the band after the
        peak; NaN if never), ``band_k``, ``reference_k``.
    """
    t, v, t0 = _prepare(t_s, y, t0_s)
    ref = float(v[0]) if reference is None else float(reference)
    band = float(band_k)
    if not (math.isfinite(band) and band > 0):
        raise RangeError(f"band_k {band_k!r} K must be positive")
    dev = v - ref
    ipk = int(np.argmax(np.abs(dev)))
    outside = np.abs(dev) > band
    back = np.flatnonzero(~outside[ipk:])
    return {
        "peak_k": float(abs(dev[ipk])),
        "peak_deviation_k": float(dev[ipk]),
        "peak_time_s": float(t[ipk] - t0),
        "settling_time_s": _settling(t, outside, t0),
        "return_time_s": float(t[ipk + back[0]] - t0) if back.size else math.nan,
        "band_k": band,
        "reference_k": ref,
    }
