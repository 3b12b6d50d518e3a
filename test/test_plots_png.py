"""The run plots, the P-V loop and the cool-down plot are written as valid, non-trivial PNG files."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from cryocooler_ros.errors import RangeError
from cryocooler_ros.plots import plot_cooldown, plot_pv_loop, plot_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _check_png(path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    img = imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 400, (path, img.shape)
    assert float(np.std(img[..., :3])) > 0.01, f"{path} is blank"  # something was drawn


def _channels(n: int = 2000, duration_s: float = 2700.0) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, duration_s, n)
    sp = np.where(t < 900.0, 150.0, 145.0)
    temp = np.where(t < 600.0, 150.0 + 150.0 * np.exp(-t / 80.0), sp)
    load = np.where((t >= 1800.0) & (t < 1860.0), 0.5, 0.0)
    cur = np.where(t < 600.0, 2.0, 1.55)
    return {"time_s": t, "cold_tip_k": temp, "setpoint_k": sp, "filtered_setpoint_k": sp, "current_a": cur,
            "load_w": load, "input_power_w": 3.0 * cur**2, "mode": np.where(t < 600.0, "COOLDOWN", "IMAGING")}


def test_plot_run_writes_every_figure(tmp_path):
    paths = plot_run(_channels(), tmp_path / "plots", "Fig. 16 (synthetic)")
    assert [p.name for p in paths] == ["temperature.png", "temperature_zoom.png", "current.png", "load.png",
                                       "overview.png"]
    for p in paths:
        assert p.parent == tmp_path / "plots"
        _check_png(p)


def test_plot_run_leaves_out_missing_channels(tmp_path):
    ch = _channels(n=200, duration_s=300.0)  # short run: seconds axis, starts at the set-point: no zoom
    ch["cold_tip_k"] = ch["setpoint_k"] + 0.05 * np.sin(ch["time_s"] / 10.0)
    for name in ("current_a", "filtered_setpoint_k", "mode"):
        del ch[name]
    ch["load_w"] = np.full(200, np.nan)
    paths = plot_run(ch, tmp_path, "short")
    assert [p.name for p in paths] == ["temperature.png", "overview.png"]
    for p in paths:
        _check_png(p)


def test_plot_run_refuses_bad_channels(tmp_path):
    with pytest.raises(RangeError, match="time_s"):
        plot_run({"cold_tip_k": np.ones(3)}, tmp_path, "x")
    ch = _channels(n=50)
    ch["current_a"] = ch["current_a"][:-1]
    with pytest.raises(RangeError, match="current_a"):
        plot_run(ch, tmp_path, "x")
    assert not any(tmp_path.iterdir())


def test_pv_loop_and_cooldown(tmp_path):
    phase = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    v = 8.5e-6 + 0.8e-6 * np.cos(phase)
    p = 14.7e5 - 1.0e5 * np.cos(phase + 0.3)
    _check_png(plot_pv_loop(v, p, tmp_path / "pv.png", "P-V loop"))
    t = np.linspace(0.0, 2400.0, 500)
    _check_png(plot_cooldown(t, 140.0 + 160.0 * np.exp(-t / 300.0), tmp_path / "cool" / "cooldown.png"))
    with pytest.raises(RangeError, match="equal length"):
        plot_pv_loop(v, p[:-1], tmp_path / "bad.png", "x")
    with pytest.raises(RangeError, match="paper_minutes"):
        plot_cooldown(t, t, tmp_path / "bad.png", paper_minutes=0.0)
    assert not (tmp_path / "bad.png").exists()


def test_pv_loop_of_the_plant(tmp_path):
    from cryocooler_ros.model.params import PlantParams
    from cryocooler_ros.model.plant import Plant

    plant = Plant(PlantParams.load(), initial_cold_tip_k=151.0)
    plant.advance(0.02, 1.55, 0.0)
    v, p = plant.pv_loop()
    assert np.ptp(v) > 0 and np.ptp(p) > 0
    _check_png(plot_pv_loop(v, p, tmp_path / "pv.png", "P-V loop at 1.55 A"))


def test_close_mode_labels_are_stacked_not_overlaid():
    from cryocooler_ros.plots import MODE_LABEL_GAP, _label_rows

    span = 3600.0
    close = MODE_LABEL_GAP * span / 4
    rows = _label_rows([0.0, close, 2 * close, 0.5 * span, 0.5 * span + close, 0.9 * span], span)
    assert rows[:3] == [0, 1, 2]  # OFF -> COOLDOWN -> IMAGING within a few minutes: three rows
    assert rows[3:] == [0, 1, 0]  # far from the others: back to the top row
