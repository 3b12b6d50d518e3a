"""PNG plots of a run in the style of the paper's figures (matplotlib, Agg canvas, no pyplot state).

* :func:`plot_run`: cold-tip temperature vs time with the commanded and filtered set-point (Figs 8-16), the motor
  current command, the detector load, and an overview of all three (plus input power) on a shared time axis.
* :func:`plot_pv_loop`: one cycle's P-V loop (Fig. 2), from ``Plant.pv_loop()``.
* :func:`plot_cooldown`: cool-down from ambient against the paper's 20 minutes (Fig. 7).

Channel names (arrays of equal length): ``time_s``, ``cold_tip_k`` (required), ``setpoint_k``,
``filtered_setpoint_k``, ``current_a``, ``load_w``, ``input_power_w``, ``mode`` (optional; missing or all-NaN
channels are left out).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from .errors import RangeError

__all__ = ["plot_cooldown", "plot_pv_loop", "plot_run"]

MINUTES_ABOVE_S = 600.0
"""Time axes are in minutes for runs longer than this (s), in seconds otherwise."""
ZOOM_MARGIN_K = 2.0
"""The zoomed temperature plot starts when the cold tip first comes within this of the set-point (K)."""
DPI = 120
FIGSIZE = (8.0, 4.5)
COLORS = {"temp": "tab:blue", "setpoint": "black", "filtered": "tab:orange", "current": "tab:red",
          "load": "tab:green", "power": "tab:purple", "mode": "0.5"}


def _figure(nrows: int = 1, height: float | None = None) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(FIGSIZE[0], height or FIGSIZE[1]), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    for ax in axes:
        ax.grid(True, alpha=0.35)
    return fig, list(axes)


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def _time_axis(t_s: np.ndarray) -> tuple[np.ndarray, str]:
    span = float(t_s[-1] - t_s[0]) if t_s.size else 0.0
    return (t_s / 60.0, "Time (min)") if span > MINUTES_ABOVE_S else (t_s, "Time (s)")


def _channel(channels: Mapping[str, ArrayLike], name: str, n: int) -> np.ndarray | None:
    """Float channel of length ``n``, or None if missing or without any finite value."""
    if name not in channels:
        return None
    v = np.asarray(channels[name])
    if v.shape != (n,):
        raise RangeError(f"channel {name!r} has shape {v.shape}, time_s has ({n},)")
    try:
        v = v.astype(float)
    except ValueError:
        return None
    return v if np.any(np.isfinite(v)) else None


def _mode_changes(channels: Mapping[str, ArrayLike], n: int) -> list[tuple[int, str]]:
    """(index, new mode) at every change of the ``mode`` channel, including the first sample."""
    if "mode" not in channels:
        return []
    m = np.asarray(channels["mode"])
    if m.shape != (n,) or n == 0:
        return []
    labels = [str(x) for x in m]
    return [(i, labels[i]) for i in range(n) if i == 0 or labels[i] != labels[i - 1]]


MODE_LABEL_ROWS = 3  # labels closer than MODE_LABEL_GAP of the x span are stacked in up to this many rows
MODE_LABEL_GAP = 0.12
MODE_LABEL_ROW_PT = 10.0


def _label_rows(xs: list[float], span: float) -> list[int]:
    """Row (0 = top) for each mode label at ``xs`` so that labels closer than ``MODE_LABEL_GAP·span`` do not overlap."""
    rows: list[int] = []
    last_x: dict[int, float] = {}
    for xv in xs:
        row = next((r for r in range(MODE_LABEL_ROWS) if r not in last_x or xv - last_x[r] >= MODE_LABEL_GAP * span),
                   len(rows) % MODE_LABEL_ROWS)
        last_x[row] = xv
        rows.append(row)
    return rows


def _mark_modes(ax: Axes, x: np.ndarray, changes: list[tuple[int, str]]) -> None:
    if not changes:
        return
    xs = [float(x[i]) for i, _ in changes]
    span = float(x[-1] - x[0]) if len(x) > 1 else 1.0
    for k, ((i, label), row) in enumerate(zip(changes, _label_rows(xs, span or 1.0), strict=True)):
        if k:
            ax.axvline(x[i], color=COLORS["mode"], linestyle=":", linewidth=1.0)
        ax.annotate(label, xy=(x[i], 1.0), xycoords=("data", "axes fraction"),
                    xytext=(3, -3 - row * MODE_LABEL_ROW_PT), textcoords="offset points", va="top", fontsize=8,
                    color=COLORS["mode"])


def _temperature(ax: Axes, x: np.ndarray, temp: np.ndarray, sp: np.ndarray | None, fsp: np.ndarray | None) -> None:
    ax.plot(x, temp, color=COLORS["temp"], linewidth=1.2, label="Cold-tip temperature")
    if sp is not None:
        ax.plot(x, sp, color=COLORS["setpoint"], linestyle="--", linewidth=1.0, drawstyle="steps-post",
                label="Set-point (commanded)")
    if fsp is not None:
        ax.plot(x, fsp, color=COLORS["filtered"], linestyle="-.", linewidth=1.0, label="Set-point (filtered)")
    ax.set_ylabel("Temperature (K)")
    ax.legend(loc="best", fontsize=8)


def _wrap(title: str, width: int = 80) -> str:
    """Titles longer than a figure is wide go on two lines."""
    import textwrap

    return "\n".join(textwrap.wrap(title, width)) or title


def plot_run(channels: Mapping[str, ArrayLike], out_dir: str | Path, title: str) -> list[Path]:
    """Write the run's PNG plots into ``out_dir``; returns their paths.

    Files: ``temperature.png`` (cold tip with commanded and filtered set-point), ``temperature_zoom.png`` (from the
    first approach within ``ZOOM_MARGIN_K`` of the set-point, if that is later than the start, e.g. after a
    cool-down), ``current.png`` (motor current command), ``load.png`` (detector load), ``overview.png``
    (temperature, current, load and input power on one time axis). Mode changes are marked with dotted lines.
    """
    out = Path(out_dir)
    if "time_s" not in channels or "cold_tip_k" not in channels:
        raise RangeError("plot_run needs the channels 'time_s' and 'cold_tip_k'")
    t = np.asarray(channels["time_s"], dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise RangeError(f"time_s must be 1-D with at least 2 samples, got shape {t.shape}")
    n = t.size
    temp = _channel(channels, "cold_tip_k", n)
    if temp is None:
        raise RangeError("cold_tip_k has no finite sample")
    sp, fsp = _channel(channels, "setpoint_k", n), _channel(channels, "filtered_setpoint_k", n)
    current, load = _channel(channels, "current_a", n), _channel(channels, "load_w", n)
    power = _channel(channels, "input_power_w", n)
    modes = _mode_changes(channels, n)
    x, xlabel = _time_axis(t)
    paths: list[Path] = []

    fig, (ax,) = _figure()
    _temperature(ax, x, temp, sp, fsp)
    _mark_modes(ax, x, modes)
    ax.set_xlabel(xlabel)
    ax.set_title(_wrap(f"{title}: cold-tip temperature"))
    paths.append(_save(fig, out / "temperature.png"))

    if sp is not None:
        near = np.flatnonzero(np.abs(temp - sp) <= ZOOM_MARGIN_K)
        if near.size and near[0] > 0 and n - near[0] >= 2:
            sl = slice(int(near[0]), None)
            fig, (ax,) = _figure()
            _temperature(ax, x[sl], temp[sl], sp[sl], None if fsp is None else fsp[sl])
            active = [(0, m) for i, m in modes if i <= sl.start][-1:]  # the mode at the zoom's start
            _mark_modes(ax, x[sl], active + [(i - sl.start, m) for i, m in modes if i > sl.start])
            ax.set_xlabel(xlabel)
            ax.set_title(_wrap(f"{title}: cold-tip temperature near the set-point"))
            paths.append(_save(fig, out / "temperature_zoom.png"))

    for values, name, label, color, fname in ((current, "Motor current command", "Current (A)", "current",
                                               "current.png"),
                                              (load, "Detector load", "Heat load (W)", "load", "load.png")):
        if values is None:
            continue
        fig, (ax,) = _figure()
        ax.plot(x, values, color=COLORS[color], linewidth=1.2, drawstyle="steps-post")
        _mark_modes(ax, x, modes)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.set_title(_wrap(f"{title}: {name.lower()}"))
        paths.append(_save(fig, out / fname))

    panels = [p for p in ((current, "Current (A)", "current"), (load, "Load (W)", "load"),
                          (power, "Input power (W)", "power")) if p[0] is not None]
    fig, axes = _figure(1 + len(panels), height=2.2 * (1 + len(panels)) + 0.6)
    _temperature(axes[0], x, temp, sp, fsp)
    _mark_modes(axes[0], x, modes)
    for ax, (values, label, color) in zip(axes[1:], panels, strict=True):
        ax.plot(x, values, color=COLORS[color], linewidth=1.2, drawstyle="steps-post")
        ax.set_ylabel(label)
        for i, _ in modes[1:]:
            ax.axvline(x[i], color=COLORS["mode"], linestyle=":", linewidth=1.0)
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(_wrap(title))
    paths.append(_save(fig, out / "overview.png"))
    return paths


def plot_pv_loop(volume_m3: ArrayLike, pressure_pa: ArrayLike, path: str | Path, title: str) -> Path:
    """One cycle's P-V diagram (Fig. 2): volume in cm³, pressure in bar; the legend gives the cycle work ∮p dV."""
    v = np.asarray(volume_m3, dtype=float)
    p = np.asarray(pressure_pa, dtype=float)
    if v.ndim != 1 or v.shape != p.shape or v.size < 3:
        raise RangeError(f"volume and pressure must be 1-D of equal length >= 3, got {v.shape} and {p.shape}")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(p))):
        raise RangeError("volume and pressure must be finite")
    vc, pc = np.append(v, v[0]), np.append(p, p[0])  # closed loop
    work_j = float(np.sum(0.5 * (pc[1:] + pc[:-1]) * np.diff(vc)))
    fig, (ax,) = _figure()
    label = (f"−∮p dV = {-work_j:.3g} J per cycle (net work on the gas)" if work_j < 0
             else f"∮p dV = {work_j:.3g} J per cycle (net work by the gas)")
    ax.plot(vc * 1e6, pc / 1e5, color=COLORS["temp"], linewidth=1.5, label=label)
    k = max(1, v.size // 8)
    for i in range(0, v.size - 1, k):  # arrows along the cycle direction
        ax.annotate("", xy=(v[i + 1] * 1e6, p[i + 1] / 1e5), xytext=(v[i] * 1e6, p[i] / 1e5),
                    arrowprops={"arrowstyle": "->", "color": COLORS["temp"]})
    ax.set_xlabel("Volume (cm³)")
    ax.set_ylabel("Pressure (bar)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, Path(path))


def plot_cooldown(time_s: ArrayLike, temperature_k: ArrayLike, path: str | Path, paper_minutes: float = 20.0,
                  title: str = "Start-up cool-down") -> Path:
    """Cold-tip temperature vs time in minutes (Fig. 7), with the paper's cool-down time as a dashed line."""
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(temperature_k, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2:
        raise RangeError(f"time and temperature must be 1-D of equal length >= 2, got {t.shape} and {y.shape}")
    if not (np.isfinite(paper_minutes) and paper_minutes > 0):
        raise RangeError(f"paper_minutes: {paper_minutes!r} must be a positive number")
    fig, (ax,) = _figure()
    ax.plot(t / 60.0, y, color=COLORS["temp"], linewidth=1.5, label="Cold-tip temperature (model)")
    ax.axvline(paper_minutes, color=COLORS["setpoint"], linestyle="--", linewidth=1.0,
               label=f"Paper: cool-down time {paper_minutes:g} min")
    ax.set_xlabel("Time (min)")
    ax.set_ylabel("Temperature (K)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, Path(path))
