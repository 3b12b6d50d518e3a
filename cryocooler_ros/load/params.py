"""The load injector's parameters, declared once (``config/load_injector.yaml``, node ``load_injector``)."""

from __future__ import annotations

import os

from ..config import config_path, load_node_params
from ..paramspec import ParamSpec

__all__ = ["LOAD_PARAMS", "NODE_NAME", "PARAMS_FILE", "load_load_params"]

NODE_NAME = "load_injector"
PARAMS_FILE = "load_injector.yaml"

LOAD_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("load.base_load_w", "float", 0.0, "constant detector load always added to the profile's power "
              "(the plant's own parasitic leak is modelled in the plant, not here)", "W", 0.0, 10.0),
    ParamSpec("load.max_load_w", "float", 1.0, "highest total load (base + profile) accepted; a request that "
              "would exceed it is refused", "W", 0.0, 10.0),
    ParamSpec("load.max_width_s", "float", 3600.0, "longest pulse width accepted (triggered pulses and the "
              "pulses of configured profiles)", "s", 0.0, 86400.0),
    ParamSpec("publish.period_s", "float", 0.1, "period of the load topic on the node's clock (real or "
              "simulated); edges land on the first sample at or after them", "s", 0.001, 60.0, read_only=True),
    ParamSpec("publish.state_period_s", "float", 1.0, "period of the injector's state topic (telemetry)", "s",
              0.01, 60.0, read_only=True),
    ParamSpec("profiles.directory", "str", "loads", "folder of named load profiles, one <name>.yaml each: a "
              "sub-folder of the package's config/ or an absolute path", read_only=True),
    ParamSpec("profiles.default", "str", "", "profile started when the node starts ('' = base load only)",
              read_only=True),
)


def load_load_params(path: str | os.PathLike[str] | None = None) -> dict:
    """Checked parameters from ``path`` (default: the shipped ``config/load_injector.yaml``), flat dotted names."""
    return load_node_params(path or config_path(PARAMS_FILE), NODE_NAME, LOAD_PARAMS)
