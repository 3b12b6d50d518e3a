"""Reproduction of the paper's Table 3 (1-DOF Kp 7.5 / 15 and 2-DOF Kp 10, Ki 0.3) on the calibrated plant.

One protocol for all three cases, as on the rig (the paper gives neither the step, nor the band, nor the pulse
duration; the choices are in :class:`Table3Setup` and docs/controller.md):

1. The plant starts at the steady state of the current that holds ``initial_setpoint_k`` with no load; the
   controller runs open loop at that current, then enters closed loop at ``initial_setpoint_k`` (bumpless) and
   the loop settles.
2. Set-point step of ``step_k`` at t = 0: peak time, overshoot and settling time of the diode reading.
3. After the set-point response, a ``load_w`` heat pulse of ``pulse_s`` seconds: peak deviation, its time and
   settling time back inside the same band.

The band is ``band_fraction`` of the step (2 % of the 10 K step = 0.2 K); the peak
is the first sample within ``resolution_k`` of the extreme (a monotonic response has no peak worth the name; the
diode's resolution decides when it "arrives").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .closed_loop import piecewise, simulate
from .controller import CryoController
from .metrics import disturbance_info, step_info
from .params import ControllerConfig, load_controller_params

__all__ = ["CASES", "PAPER_TABLE3", "Table3Setup", "format_table3", "run_case", "table3_rows"]

CASES: dict[str, dict[str, Any]] = {
    "1dof_kp7.5": {"structure": "1dof", "gains.kp": 7.5, "gains.ki": 0.3},
    "1dof_kp15": {"structure": "1dof", "gains.kp": 15.0, "gains.ki": 0.3},
    "2dof_kp10": {"structure": "2dof", "gains.kp": 10.0, "gains.ki": 0.3},
}
"""The paper's three controllers (Table 3), verbatim."""

PAPER_TABLE3: dict[str, dict[tuple[str, str], float | None]] = {
    "1dof_kp7.5": {("setpoint", "peak_time_s"): 43.0, ("setpoint", "overshoot_k"): 0.0,
                   ("setpoint", "settling_s"): 72.0, ("disturbance", "peak_time_s"): 19.0,
                   ("disturbance", "peak_k"): 1.0, ("disturbance", "settling_s"): 33.0},
    "1dof_kp15": {("setpoint", "peak_time_s"): 48.0, ("setpoint", "overshoot_k"): 3.4,
                  ("setpoint", "settling_s"): 207.0, ("disturbance", "peak_time_s"): 17.0,
                  ("disturbance", "peak_k"): 0.5, ("disturbance", "settling_s"): 27.0},
    "2dof_kp10": {("setpoint", "peak_time_s"): None, ("setpoint", "overshoot_k"): 0.0,
                  ("setpoint", "settling_s"): 240.0, ("disturbance", "peak_time_s"): 18.0,
                  ("disturbance", "peak_k"): 0.5, ("disturbance", "settling_s"): 30.0},
}
"""Paper Table 3 ("–" for overshoot read as none = 0 K; the 2-DOF peak time is not given)."""

METRICS: tuple[tuple[str, str], ...] = (
    ("setpoint", "peak_time_s"), ("setpoint", "overshoot_k"), ("setpoint", "settling_s"),
    ("disturbance", "peak_time_s"), ("disturbance", "peak_k"), ("disturbance", "settling_s"),
)


@dataclass(frozen=True)
class Table3Setup:
    """The experiment protocol (one for all cases). Temperatures K, times s, load W."""

    initial_setpoint_k: float = 151.0
    """Operating point before the step (the paper's 151 K)."""
    step_k: float = -10.0
    """Set-point step (K); negative = colder."""
    band_fraction: float = 0.02
    """Settling band as a fraction of |step_k| (2 %: 0.2 K for the 10 K step), used for both responses."""
    load_w: float = 0.5
    """Disturbance: heat pulse on the cold tip (W), as in the paper."""
    pulse_s: float = 18.0
    """Pulse duration (s)."""
    open_loop_s: float = 300.0
    """Open-loop settling at the holding current before closing the loop."""
    closed_loop_settle_s: float = 300.0
    """Closed-loop settling before the set-point step."""
    setpoint_window_s: float = 600.0
    """Set-point response window; the pulse starts at its end."""
    disturbance_window_s: float = 300.0
    """Disturbance response window."""
    resolution_k: float = 0.01
    """Peak = first sample within this of the extreme (the diode's resolution, about 10 mK)."""
    substeps: int = 4
    """Plant steps per controller period (resolves the response between samples)."""


def _holding_current_a(plant_params: Any, cold_tip_k: float, max_current_a: float) -> float:
    from scipy.optimize import brentq

    from ..model.steady_state import steady_operating_point

    def excess(i: float) -> float:
        return steady_operating_point(plant_params, i).cold_tip_k - cold_tip_k

    return float(brentq(excess, 1e-3, max_current_a, xtol=1e-6))


def run_case(
    case: str,
    params: Mapping[str, Any] | None = None,
    plant_params: Any = None,
    setup: Table3Setup | None = None,
    *,
    plant: Any = None,
    holding_current_a: float | None = None,
) -> dict[str, Any]:
    """Simulate one Table 3 case; returns the two responses' time series and metrics.

    ``params``: flat controller parameters (default ``config/controller.yaml``); the case's structure and gains
    override them. ``plant_params``: a ``PlantParams`` (default ``PlantParams.load()``). A stand-in ``plant``
    (already at ``initial_setpoint_k``) with its ``holding_current_a`` replaces the real plant (for tests).
    """
    setup = setup or Table3Setup()
    flat = dict(load_controller_params() if params is None else params)
    flat.update(CASES[case])
    cfg = ControllerConfig.from_params(flat)
    t0, t1 = setup.initial_setpoint_k, setup.initial_setpoint_k + setup.step_k
    if plant is None:
        from ..model.params import PlantParams
        from ..model.plant import Plant

        pp = PlantParams.load() if plant_params is None else plant_params
        i_hold = _holding_current_a(pp, t0, min(cfg.current_max_a, pp.drive__max_current_a))
        plant = Plant(pp, initial_cold_tip_k=t0)
    elif holding_current_a is None:
        raise ValueError("a stand-in plant needs its holding_current_a")
    else:
        i_hold = holding_current_a
    ctl = CryoController(replace(cfg, startup_mode="off"))
    ctl.set_open_loop(i_hold)
    simulate(plant, ctl, duration_s=setup.open_loop_s, substeps=1)
    ctl.set_closed_loop(t0)
    simulate(plant, ctl, duration_s=setup.closed_loop_settle_s, substeps=1)
    sp = simulate(plant, ctl, duration_s=setup.setpoint_window_s, setpoint_k=t1, substeps=setup.substeps)
    band = setup.band_fraction * abs(setup.step_k)
    sp_info = step_info(sp["t_s"], sp["sensor_k"], initial=t0, final=t1, band_k=band, resolution_k=setup.resolution_k)
    pulse = piecewise([(0.0, setup.load_w), (setup.pulse_s, 0.0)])
    dist = simulate(plant, ctl, duration_s=setup.disturbance_window_s, load_w=pulse, substeps=setup.substeps)
    d_info = disturbance_info(dist["t_s"], dist["sensor_k"], reference=t1, band_k=band)
    return {"setpoint": sp, "disturbance": dist, "setpoint_info": sp_info, "disturbance_info": d_info,
            "holding_current_a": i_hold, "band_k": band}


def table3_rows(
    params: Mapping[str, Any] | None = None,
    plant_params: Any = None,
    setup: Table3Setup | None = None,
) -> list[dict[str, Any]]:
    """Table 3, paper beside model: one row per (case, response, metric); ``paper`` is None where not given.

    Keys: ``case`` ("1dof_kp7.5" | "1dof_kp15" | "2dof_kp10"), ``response`` ("setpoint" | "disturbance"),
    ``metric`` ("peak_time_s" | "overshoot_k" | "settling_s" | "peak_k"), ``paper``, ``model``.
    """
    rows: list[dict[str, Any]] = []
    for case in CASES:
        res = run_case(case, params, plant_params, setup)
        got = {
            ("setpoint", "peak_time_s"): res["setpoint_info"]["peak_time_s"],
            ("setpoint", "overshoot_k"): res["setpoint_info"]["overshoot_k"],
            ("setpoint", "settling_s"): res["setpoint_info"]["settling_time_s"],
            ("disturbance", "peak_time_s"): res["disturbance_info"]["peak_time_s"],
            ("disturbance", "peak_k"): res["disturbance_info"]["peak_k"],
            ("disturbance", "settling_s"): res["disturbance_info"]["settling_time_s"],
        }
        for key in METRICS:
            value = got[key]
            rows.append({"case": case, "response": key[0], "metric": key[1], "paper": PAPER_TABLE3[case][key],
                         "model": None if not math.isfinite(value) else round(float(value), 3)})
    return rows


def format_table3(rows: list[dict[str, Any]]) -> str:
    """Plain-text table of :func:`table3_rows`: one line per metric, paper and model side by side."""
    def cell(v: Any) -> str:
        return "–" if v is None else f"{v:.2f}" if isinstance(v, float) and abs(v) < 10 else f"{v:.0f}"

    lines = [f"{'case':<12}{'response':<13}{'metric':<13}{'paper':>8}{'model':>9}"]
    for r in rows:
        lines.append(f"{r['case']:<12}{r['response']:<13}{r['metric']:<13}{cell(r['paper']):>8}{cell(r['model']):>9}")
    return "\n".join(lines)
