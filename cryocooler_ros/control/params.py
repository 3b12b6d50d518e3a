"""The controller's parameters, declared once (``config/controller.yaml``, node ``controller``), and their loader."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..config import config_path, load_node_params
from ..errors import RangeError
from ..paramspec import ParamSpec, validate_params
from .gains import AntiWindup, PIGains

__all__ = [
    "CONTROLLER_PARAMS",
    "MODES",
    "NODE_NAME",
    "STALE_ACTIONS",
    "STRUCTURES",
    "ControllerConfig",
    "load_controller_params",
]

NODE_NAME = "controller"
STRUCTURES: tuple[str, ...] = ("1dof", "2dof")
MODES: tuple[str, ...] = ("off", "open_loop", "closed_loop")
STALE_ACTIONS: tuple[str, ...] = ("hold", "reduce")

CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("sample_period_s", "float", 1.2, "controller sample period Ts (the paper's filter a=0.98 and the "
              "2-DOF settling of 240 s imply Ts of about 1.2 s)", "s", 0.01, 60.0, read_only=True),
    ParamSpec("structure", "str", "2dof", "control structure: 1dof = PI on the raw set-point, 2dof = PI on the "
              "set-point filtered by eq 13", choices=STRUCTURES),
    ParamSpec("gains.kp", "float", 10.0, "proportional gain Kp (paper Table 3), drive units per K", "1/K",
              0.0, 1000.0),
    ParamSpec("gains.ki", "float", 0.3, "integral gain Ki = Kp/tau_i (paper Table 3), drive units per K s",
              "1/(K s)", 0.0, 1000.0),
    ParamSpec("setpoint_filter.a", "float", 0.98, "set-point filter coefficient a of eq 13 per sample "
              "(time constant -Ts/ln a)", "", 0.0, 0.9999),
    ParamSpec("drive.gain_a_per_unit", "float", 0.01, "drive electronics: motor current per controller output "
              "unit (the PI computes in drive units, the amplifier delivers amperes)", "A", 1e-6, 10.0,
              read_only=True),
    ParamSpec("drive.current_min_a", "float", 0.0, "lowest motor current the drive delivers", "A", 0.0, 10.0,
              read_only=True),
    ParamSpec("drive.current_max_a", "float", 2.0, "highest motor current the drive delivers", "A", 0.0, 10.0,
              read_only=True),
    ParamSpec("antiwindup.strategy", "str", "back_calculation", "integrator behaviour at saturation",
              choices=tuple(m.value for m in AntiWindup)),
    ParamSpec("antiwindup.tracking_time_s", "float", 10.0, "back-calculation tracking time constant Tt", "s",
              0.01, 1e4),
    ParamSpec("sensor.min_k", "float", 1.4, "lowest temperature accepted as a valid sample (DT-670 range)", "K",
              0.0, 1000.0),
    ParamSpec("sensor.max_k", "float", 500.0, "highest temperature accepted as a valid sample (DT-670 range)", "K",
              0.0, 1000.0),
    ParamSpec("setpoint.min_k", "float", 40.0, "lowest set-point accepted", "K", 0.0, 1000.0),
    ParamSpec("setpoint.max_k", "float", 300.0, "highest set-point accepted", "K", 0.0, 1000.0),
    ParamSpec("stale.periods", "int", 3, "sample periods without a valid sample before the input is stale", "",
              1, 10000),
    ParamSpec("stale.action", "str", "hold", "output while stale: hold the last current or reduce it to "
              "stale.reduced_current_a", choices=STALE_ACTIONS),
    ParamSpec("stale.reduced_current_a", "float", 0.0, "current commanded while stale with action 'reduce'", "A",
              0.0, 10.0),
    ParamSpec("startup.mode", "str", "off", "mode at start-up", choices=MODES),
    ParamSpec("startup.current_a", "float", 0.0, "open-loop current at start-up (mode open_loop)", "A", 0.0, 10.0),
    ParamSpec("startup.setpoint_k", "float", 151.0, "set-point at start-up", "K", 0.0, 1000.0),
)


@dataclass(frozen=True)
class ControllerConfig:
    """Checked controller configuration (see :data:`CONTROLLER_PARAMS` for meanings and units)."""

    sample_period_s: float
    structure: str
    gains: PIGains
    filter_a: float
    drive_gain_a_per_unit: float
    current_min_a: float
    current_max_a: float
    antiwindup: AntiWindup
    tracking_time_s: float
    sensor_min_k: float
    sensor_max_k: float
    setpoint_min_k: float
    setpoint_max_k: float
    stale_periods: int
    stale_action: str
    stale_reduced_current_a: float
    startup_mode: str
    startup_current_a: float
    startup_setpoint_k: float

    @classmethod
    def from_params(cls, params: Mapping[str, Any] | None = None, **overrides: Any) -> ControllerConfig:
        """Build from a flat dict of dotted names (missing names take their defaults); ``overrides`` use the
        dotted names with ``.`` replaced by ``__`` (e.g. ``gains__kp=7.5``). Cross-field checks included."""
        flat = dict(params or {})
        flat.update({k.replace("__", "."): v for k, v in overrides.items()})
        p = validate_params(flat, CONTROLLER_PARAMS, require_all=False, where="controller")
        cfg = cls(
            sample_period_s=p["sample_period_s"],
            structure=p["structure"],
            gains=PIGains(p["gains.kp"], p["gains.ki"]).validate(),
            filter_a=p["setpoint_filter.a"],
            drive_gain_a_per_unit=p["drive.gain_a_per_unit"],
            current_min_a=p["drive.current_min_a"],
            current_max_a=p["drive.current_max_a"],
            antiwindup=AntiWindup.parse(p["antiwindup.strategy"]),
            tracking_time_s=p["antiwindup.tracking_time_s"],
            sensor_min_k=p["sensor.min_k"],
            sensor_max_k=p["sensor.max_k"],
            setpoint_min_k=p["setpoint.min_k"],
            setpoint_max_k=p["setpoint.max_k"],
            stale_periods=p["stale.periods"],
            stale_action=p["stale.action"],
            stale_reduced_current_a=p["stale.reduced_current_a"],
            startup_mode=p["startup.mode"],
            startup_current_a=p["startup.current_a"],
            startup_setpoint_k=p["startup.setpoint_k"],
        )
        cfg.check()
        return cfg

    def check(self) -> None:
        """Cross-field checks; raise :class:`RangeError` naming the fields."""
        pairs = (
            ("drive.current_min_a", self.current_min_a, "drive.current_max_a", self.current_max_a),
            ("sensor.min_k", self.sensor_min_k, "sensor.max_k", self.sensor_max_k),
            ("setpoint.min_k", self.setpoint_min_k, "setpoint.max_k", self.setpoint_max_k),
        )
        for lo_name, lo, hi_name, hi in pairs:
            if not lo < hi:
                raise RangeError(f"controller: {lo_name} ({lo:g}) must be below {hi_name} ({hi:g})")
        for name, value in (("stale.reduced_current_a", self.stale_reduced_current_a),
                            ("startup.current_a", self.startup_current_a)):
            if not self.current_min_a <= value <= self.current_max_a:
                raise RangeError(f"controller: {name} ({value:g} A) is outside the drive limits "
                                 f"[{self.current_min_a:g}, {self.current_max_a:g}] A")
        if not self.setpoint_min_k <= self.startup_setpoint_k <= self.setpoint_max_k:
            raise RangeError(f"controller: startup.setpoint_k ({self.startup_setpoint_k:g} K) is outside "
                             f"[{self.setpoint_min_k:g}, {self.setpoint_max_k:g}] K")


def load_controller_params(path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Read and check the controller's params file (default: the shipped ``config/controller.yaml``)."""
    path = config_path("controller.yaml") if path is None else path
    params = load_node_params(path, NODE_NAME, CONTROLLER_PARAMS)
    ControllerConfig.from_params(params)
    return params
