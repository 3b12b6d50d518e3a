"""Metrics of a recorded run (what ``cryocooler scenario run`` prints): step metrics per set-point step, disturbance
metrics per load change, max deviation from the set-point in closed loop, time inside the ±0.1 K band, mean
electrical power. Built on :mod:`cryocooler_ros.control.metrics`; the result is JSON-serialisable (NaN -> None).

Events and windows
------------------
* A set-point step is a change of ``setpoint_k`` between two finite values while in closed loop (changes in
  open loop, e.g. during COOLDOWN, are counted in ``ignored_setpoint_changes``). A load change is a change of
  ``load_w``. Consecutive changing samples (a ramp) make one event, timed at its first sample.
* Each event's response window runs from the event to the next event (step or load change), to the end of closed
  loop for a step, or to the end of the run.
* Closed loop = the ``mode`` channel names a closed-loop mode (:data:`CLOSED_LOOP_MODES`; numeric codes index
  :data:`cryocooler_ros.tctm.dictionary.MODES`); without a ``mode`` channel the whole run is closed loop.
* Durations weight each sample by the time to the next one (sample and hold; the last sample counts 0 s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .control.metrics import disturbance_info, step_info
from .errors import RangeError

__all__ = ["CLOSED_LOOP_MODES", "closed_loop_mask", "scenario_metrics"]

CLOSED_LOOP_MODES: frozenset[str] = frozenset({"closed_loop", "IMAGING", "STANDBY"})
"""Mode names (controller modes and gateway modes, compared case-insensitively) that mean closed loop."""
_CLOSED_UPPER = frozenset(m.upper() for m in CLOSED_LOOP_MODES)


def _float(channels: Mapping[str, ArrayLike], name: str, n: int) -> np.ndarray | None:
    if name not in channels:
        return None
    v = np.asarray(channels[name], dtype=float)
    if v.shape != (n,):
        raise RangeError(f"channel {name!r} has shape {v.shape}, time_s has ({n},)")
    return v


def closed_loop_mask(mode: ArrayLike | None, n: int) -> np.ndarray:
    """Boolean mask of closed-loop samples from a ``mode`` channel (names or numeric codes into ``MODES``)."""
    if mode is None:
        return np.ones(n, dtype=bool)
    m = np.asarray(mode)
    if m.shape != (n,):
        raise RangeError(f"channel 'mode' has shape {m.shape}, time_s has ({n},)")
    if m.dtype.kind in "fiub":
        from .tctm.dictionary import MODES

        names = []
        for code in m.astype(float):
            ok = math.isfinite(code) and code == int(code) and 0 <= int(code) < len(MODES)
            names.append(MODES[int(code)] if ok else "")
    else:
        names = [str(x) for x in m]
    return np.array([s.upper() in _CLOSED_UPPER for s in names], dtype=bool)


def _change_events(v: np.ndarray, tol: float) -> list[tuple[int, int]]:
    """(first, last) sample index of each run of consecutive changes between finite values of ``v``."""
    d = np.abs(np.diff(v))
    changed = np.flatnonzero(np.isfinite(d) & (d > tol)) + 1  # sample i differs from i-1
    events: list[tuple[int, int]] = []
    for i in changed:
        if events and i == events[-1][1] + 1:
            events[-1] = (events[-1][0], int(i))
        else:
            events.append((int(i), int(i)))
    return events


def _clean(obj: Any) -> Any:
    """NaN/inf -> None, numpy scalars -> Python, recursively."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def _window(t: np.ndarray, y: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
    sl = slice(start, stop)
    keep = np.isfinite(y[sl])
    return t[sl][keep], y[sl][keep]


def scenario_metrics(
    channels: Mapping[str, ArrayLike],
    band_k: float = 0.1,
    settle_band_k: float | None = None,
    *,
    temperature_key: str = "cold_tip_k",
    resolution_k: float = 0.0,
    setpoint_tol_k: float = 1e-9,
    load_tol_w: float = 1e-9,
) -> dict[str, Any]:
    """Metrics of one run from its channels.

    Parameters
    ----------
    channels : mapping of str to array
        ``time_s`` (s, strictly increasing) and ``temperature_key`` (K) required; ``setpoint_k``,
        ``filtered_setpoint_k`` (K), ``load_w`` (W), ``input_power_w`` (W), ``mode`` optional. Equal lengths.
    band_k : float
        Half-width of the stability band (K) for ``time_in_band_s`` (the paper's ±0.1 K).
    settle_band_k : float, optional
        Band (K) for settling times of steps and disturbances; default ``band_k``.
    temperature_key : str
        Channel of the controlled temperature (e.g. ``"sensor_k"`` for the diode reading).
    resolution_k : float
        Passed to :func:`~cryocooler_ros.control.metrics.step_info` (peak = first sample this close to the extreme).
    setpoint_tol_k, load_tol_w : float
        Changes larger than this count as events.

    Returns
    -------
    dict
        ``duration_s``, ``samples``, ``band_k``, ``settle_band_k``, ``closed_loop_s``;
        ``setpoint_steps``: list of ``{"t_s", "from_k", "to_k", "window_s", **step_info}``;
        ``ignored_setpoint_changes``; ``disturbances``: list of ``{"t_s", "from_w", "to_w", "closed_loop",
        "window_s", **disturbance_info, "peak_temperature_k"}`` (reference = the set-point in closed loop, else the
        temperature just before the change); ``max_deviation_k`` (largest |T − set-point| in closed loop),
        ``max_deviation_signed_k``, ``max_deviation_time_s``, ``max_deviation_filtered_k`` (against the filtered
        set-point); ``time_in_band_s``, ``time_in_band_fraction`` (of closed-loop time), ``time_in_band_filtered_s``;
        ``mean_power_w``, ``mean_power_closed_loop_w``. Unavailable values are None.
    """
    if "time_s" not in channels or temperature_key not in channels:
        raise RangeError(f"scenario_metrics needs the channels 'time_s' and {temperature_key!r}")
    t = np.asarray(channels["time_s"], dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise RangeError("time_s must be finite, strictly increasing, with at least 2 samples")
    if not (math.isfinite(band_k) and band_k > 0):
        raise RangeError(f"band_k: {band_k!r} K must be positive")
    settle = float(band_k if settle_band_k is None else settle_band_k)
    if not (math.isfinite(settle) and settle > 0):
        raise RangeError(f"settle_band_k: {settle_band_k!r} K must be positive")
    n = t.size
    y = _float(channels, temperature_key, n)
    sp = _float(channels, "setpoint_k", n)
    fsp = _float(channels, "filtered_setpoint_k", n)
    load = _float(channels, "load_w", n)
    power = _float(channels, "input_power_w", n)
    closed = closed_loop_mask(channels.get("mode"), n)
    dt = np.append(np.diff(t), 0.0)  # sample-and-hold weights

    steps_all = _change_events(sp, setpoint_tol_k) if sp is not None else []
    steps = [(a, b) for a, b in steps_all if closed[a]]
    loads = _change_events(load, load_tol_w) if load is not None else []
    event_starts = sorted({a for a, _ in steps} | {a for a, _ in loads})

    def next_event(i: int) -> int:
        later = [e for e in event_starts if e > i]
        return later[0] if later else n

    out: dict[str, Any] = {
        "duration_s": float(t[-1] - t[0]),
        "samples": n,
        "band_k": float(band_k),
        "settle_band_k": settle,
        "closed_loop_s": float(np.sum(dt[closed])),
        "setpoint_steps": [],
        "ignored_setpoint_changes": len(steps_all) - len(steps),
        "disturbances": [],
    }

    for a, b in steps:
        stop = next_event(a)
        left = np.flatnonzero(~closed[a:stop])
        if left.size:
            stop = a + int(left[0])
        tw, yw = _window(t, y, a, stop)
        entry: dict[str, Any] = {"t_s": float(t[a]), "from_k": float(sp[a - 1]), "to_k": float(sp[b]),
                                 "window_s": float(t[stop - 1] - t[a])}
        try:
            entry.update(step_info(tw, yw, t0_s=float(t[a]), initial=float(sp[a - 1]), final=float(sp[b]),
                                   band_k=settle, resolution_k=resolution_k))
        except RangeError as exc:
            entry["error"] = str(exc)
        out["setpoint_steps"].append(entry)

    for a, b in loads:
        stop = next_event(a)
        tw, yw = _window(t, y, a, stop)
        in_closed = bool(closed[a])
        if in_closed and sp is not None and math.isfinite(sp[a]):
            ref = float(sp[a])
        else:
            before = np.flatnonzero(np.isfinite(y[:a]))
            ref = float(y[before[-1]]) if before.size else math.nan
        entry = {"t_s": float(t[a]), "from_w": float(load[a - 1]), "to_w": float(load[b]), "closed_loop": in_closed,
                 "window_s": float(t[stop - 1] - t[a])}
        try:
            info = disturbance_info(tw, yw, band_k=settle, t0_s=float(t[a]),
                                    reference=ref if math.isfinite(ref) else None)
            entry.update(info)
            entry["peak_temperature_k"] = info["reference_k"] + info["peak_deviation_k"]
        except RangeError as exc:
            entry["error"] = str(exc)
        out["disturbances"].append(entry)

    out.update(_deviation(t, y, sp, fsp, closed, dt, band_k))
    out["mean_power_w"] = _mean(power, dt, np.ones(n, dtype=bool))
    out["mean_power_closed_loop_w"] = _mean(power, dt, closed)
    return _clean(out)


def _mean(v: np.ndarray | None, dt: np.ndarray, mask: np.ndarray) -> float | None:
    """Time-weighted mean of ``v`` over ``mask`` (finite samples only); None if no time."""
    if v is None:
        return None
    m = mask & np.isfinite(v)
    w = float(np.sum(dt[m]))
    return float(np.sum(v[m] * dt[m]) / w) if w > 0 else None


def _deviation(t: np.ndarray, y: np.ndarray, sp: np.ndarray | None, fsp: np.ndarray | None, closed: np.ndarray,
               dt: np.ndarray, band_k: float) -> dict[str, Any]:
    res: dict[str, Any] = {"max_deviation_k": None, "max_deviation_signed_k": None, "max_deviation_time_s": None,
                           "max_deviation_filtered_k": None, "time_in_band_s": None, "time_in_band_fraction": None,
                           "time_in_band_filtered_s": None}
    if sp is not None:
        dev = y - sp
        m = closed & np.isfinite(dev)
        if np.any(m):
            idx = np.flatnonzero(m)
            i = int(idx[np.argmax(np.abs(dev[idx]))])
            res.update(max_deviation_k=abs(float(dev[i])), max_deviation_signed_k=float(dev[i]),
                       max_deviation_time_s=float(t[i]))
            inside = float(np.sum(dt[m & (np.abs(dev) <= band_k)]))
            total = float(np.sum(dt[closed]))
            res["time_in_band_s"] = inside
            res["time_in_band_fraction"] = inside / total if total > 0 else None
    if fsp is not None:
        devf = y - fsp
        mf = closed & np.isfinite(devf)
        if np.any(mf):
            res["max_deviation_filtered_k"] = float(np.max(np.abs(devf[mf])))
            res["time_in_band_filtered_s"] = float(np.sum(dt[mf & (np.abs(devf) <= band_k)]))
    return res
