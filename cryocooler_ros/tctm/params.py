"""Parameters of the TC/TM gateway (node ``tctm_gateway``, file ``config/tctm_gateway.yaml``).

Top-level names are the valued telecommands (same name, unit and range as in the dictionary): their values are
the initial settings, and on a ROS system the node can take these TCs through ``SetParameters`` by that name. The
sections hold what no TC changes: telemetry rate, cool-down and SAFE drive, persistence counts and actions of the
health checks. A test keeps the TC-named specs equal to the dictionary.

Defaults follow the paper: the operating points are 139-151 K (1.83 A -> 139.5 K, 1.55 A -> 151.3 K); imaging at
140 K, standby warmer at 150 K to save power; PI gains of the 2-DOF case (Kp 10, Ki 0.3, a 0.98).
"""

from __future__ import annotations

import os
from typing import Any

from ..config import config_path, load_node_params
from ..paramspec import ParamSpec

__all__ = ["ACTIONS", "CHECKS", "GATEWAY_PARAMS", "NODE_NAME", "load_gateway_params"]

NODE_NAME = "tctm_gateway"
ACTIONS: tuple[str, ...] = ("event", "safe")
CHECKS: tuple[str, ...] = ("cold_tip_high", "cold_tip_low", "stability", "sensor", "saturation", "stall", "frozen",
                           "drift")
_ACTION_DEFAULT = {"cold_tip_high": "event", "cold_tip_low": "safe", "stability": "event", "sensor": "safe",
                   "saturation": "event", "stall": "event", "frozen": "safe", "drift": "event"}
_PERSISTENCE_DEFAULT = {"cold_tip_high": 5, "cold_tip_low": 5, "stability": 10, "sensor": 3, "saturation": 1,
                        "stall": 2, "frozen": 30, "drift": 3}
DRIVE_MAX_A = 2.2
"""Highest drive current any gateway setting may ask for (A): the controller's ``drive.current_max_a`` in
``config/controller.yaml``, so that every accepted current reaches the drive (a test keeps them equal)."""
_PERSISTENCE_UNIT = {"stall": "windows", "sensor": "evaluations", "frozen": "repeated samples",
                     "drift": "controller samples"}
# Steady-state load line of the calibrated plant (config/plant.yaml; cryocooler_ros.model.steady_state
# current_for_cold_tip): drive current that holds the cold tip at each temperature without load, and the extra
# current per watt of heat load there. test/test_tctm_health.py keeps it equal to the plant's.
_LOAD_LINE_K = [135.0, 137.5, 140.0, 142.5, 145.0, 147.5, 150.0, 152.5, 155.0, 157.5, 160.0]
_LOAD_LINE_A = [2.1381, 1.9393, 1.8168, 1.7307, 1.6661, 1.6157, 1.5753, 1.5424, 1.5151, 1.4922, 1.4728]
_LOAD_LINE_A_PER_W = [1.744, 1.295, 1.123, 1.028, 0.966, 0.924, 0.892, 0.869, 0.851, 0.837, 0.826]

_TC_INITIAL: tuple[ParamSpec, ...] = (
    ParamSpec("setpoint_k", "float", 140.0, "Initial imaging set-point (TC setpoint_k)", "K", 120.0, 200.0),
    ParamSpec("standby_setpoint_k", "float", 150.0, "Initial power-saving standby set-point (TC standby_setpoint_k)",
              "K", 120.0, 200.0),
    ParamSpec("controller", "str", "2dof", "Initial PI structure (TC controller)", choices=("1dof", "2dof")),
    ParamSpec("kp", "float", 10.0, "Initial proportional gain (TC kp)", "1", 0.0, 100.0),
    ParamSpec("ki", "float", 0.3, "Initial integral gain (TC ki)", "1", 0.0, 10.0),
    ParamSpec("filter_a", "float", 0.98, "Initial 2-DOF set-point filter coefficient, < 1 (TC filter_a)", "1",
              0.0, 1.0),
    ParamSpec("open_loop_current_a", "float", 1.55, "Initial OPEN_LOOP drive current (TC open_loop_current_a)",
              "A", 0.0, DRIVE_MAX_A),
    ParamSpec("base_load_w", "float", 0.0, "Initial base heat load for the load injector (TC base_load_w)", "W",
              0.0, 2.0),
    ParamSpec("cold_tip_high_limit_k", "float", 180.0, "Cold tip too warm in closed loop (TC cold_tip_high_limit_k)",
              "K", 100.0, 320.0),
    ParamSpec("cold_tip_low_limit_k", "float", 125.0, "Cold tip over-cooled while driven (TC cold_tip_low_limit_k)",
              "K", 80.0, 200.0),
    ParamSpec("stability_band_k", "float", 0.1, "Stability band half-width in IMAGING (TC stability_band_k)", "K",
              0.01, 5.0),
    ParamSpec("saturation_limit_s", "float", 120.0, "Longest saturated current command in closed loop "
              "(TC saturation_limit_s)", "s", 1.0, 3600.0),
    ParamSpec("stall_min_drop_k", "float", 1.0, "Least cold-tip drop per stall window in COOLDOWN "
              "(TC stall_min_drop_k)", "K", 0.01, 100.0),
)

_STATIC: tuple[ParamSpec, ...] = (
    ParamSpec("tm.rate_hz", "float", 1.0, "Housekeeping packet rate", "Hz", 0.01, 50.0),
    ParamSpec("initial_mode", "str", "OFF", "Mode at start-up", choices=("OFF", "OPEN_LOOP"), read_only=True),
    ParamSpec("cooldown.current_a", "float", 2.0, "Open-loop drive during COOLDOWN (fast approach)", "A", 0.0,
              DRIVE_MAX_A),
    ParamSpec("cooldown.handover_band_k", "float", 1.0, "COOLDOWN hands over to IMAGING when the cold tip is at "
              "most this far above the imaging set-point", "K", 0.01, 50.0),
    ParamSpec("cooldown.handover_persistence", "int", 3, "Consecutive valid samples inside the hand-over band "
              "needed", "samples", 1, 1000),
    ParamSpec("safe.current_a", "float", 1.0, "Reduced open-loop drive in SAFE", "A", 0.0, DRIVE_MAX_A),
    ParamSpec("limits.max_stroke_m", "float", 1.8e-3, "Over-stroke limit: a TC open_loop_current_a whose stroke at "
              "the present operating point (plant stroke per ampere) would exceed this is refused (= the plant's "
              "drive.max_stroke_m)", "m", 1e-5, 0.05),
    ParamSpec("safe.exit_mode", "str", "OFF", "Mode clear_safe goes to", choices=("OFF", "STANDBY")),
    ParamSpec("sensor.min_k", "float", 1.4, "Lowest plausible cold-tip reading (DT-670 range)", "K", 0.0, 100.0),
    ParamSpec("sensor.max_k", "float", 500.0, "Highest plausible cold-tip reading (DT-670 range)", "K", 300.0,
              1000.0),
    ParamSpec("sensor.stale_s", "float", 3.0, "A temperature sample older than this is stale", "s", 0.01, 600.0),
    ParamSpec("health.recovery_persistence", "int", 3, "Consecutive good evaluations before a tripped check is "
              "reported recovered", "evaluations", 1, 1000),
    ParamSpec("health.saturation.high_a", "float", 2.0, "Current command at or above this is saturated (used "
              "when the controller does not report saturation)", "A", 0.0, DRIVE_MAX_A),
    ParamSpec("health.saturation.low_a", "float", 0.0, "Current command at or below this is saturated (idem)", "A",
              0.0, DRIVE_MAX_A),
    ParamSpec("health.stall.window_s", "float", 120.0, "Length of one stall-check window in COOLDOWN", "s", 1.0,
              3600.0),
    ParamSpec("health.frozen.enabled", "bool", True, "Frozen-reading check on: the readout has noise (DT-670 with "
              "20 uV rms at 16 bit), so a live reading never repeats exactly for long; set false for a noise-free "
              "plant (sensor.noise_enabled false), whose settled quantised reading repeats legitimately"),
    ParamSpec("health.drift.load_line_k", "float_array", _LOAD_LINE_K, "Load-line table: cold-tip temperatures "
              "(increasing)", "K", 1.4, 500.0),
    ParamSpec("health.drift.load_line_a", "float_array", _LOAD_LINE_A, "Load-line table: drive current that holds "
              "each temperature without load", "A", 0.0, 10.0),
    ParamSpec("health.drift.load_line_a_per_w", "float_array", _LOAD_LINE_A_PER_W, "Load-line table: extra drive "
              "current per watt of heat load at each temperature", "A/W", 0.0, 100.0),
    ParamSpec("health.drift.window_s", "float", 24.0, "Averaging window of the drive current's load-line residual",
              "s", 1.0, 600.0),
    ParamSpec("health.drift.tolerance_a", "float", 0.01, "Largest plausible mean difference between the drive "
              "current and the load-line current for the reading and the load", "A", 0.0001, 1.0),
    ParamSpec("health.drift.settle_s", "float", 120.0, "The drift check waits this long after a mode change or a "
              "change of the heat load (the plant is not at equilibrium before)", "s", 0.0, 3600.0),
    ParamSpec("health.drift.max_setpoint_rate_k_per_s", "float", 0.002, "The drift check waits while the "
              "filtered set-point moves faster than this", "K/s", 0.0, 10.0),
    *(ParamSpec(f"health.{c}.persistence", "int", _PERSISTENCE_DEFAULT[c],
                f"Consecutive violations of check {c} before it trips", _PERSISTENCE_UNIT.get(c, "samples"), 1, 10000)
      for c in CHECKS),
    *(ParamSpec(f"health.{c}.action", "str", _ACTION_DEFAULT[c], f"What check {c} does when it trips",
                choices=ACTIONS) for c in CHECKS),
)

GATEWAY_PARAMS: tuple[ParamSpec, ...] = _TC_INITIAL + _STATIC
"""Every parameter of the ``tctm_gateway`` node."""


def load_gateway_params(path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Read and validate ``config/tctm_gateway.yaml`` (or ``path``); flat dotted names to values."""
    path = config_path("tctm_gateway.yaml") if path is None else path
    return load_node_params(path, NODE_NAME, GATEWAY_PARAMS)
