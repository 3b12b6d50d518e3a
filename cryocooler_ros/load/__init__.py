"""Detector heat loads: profiles (constant, pulse, pulse train, ramp, mode schedule) and the injector core.

Plain Python, no rclpy; the ``load_injector`` node is a thin adapter around :class:`LoadInjectorCore`.
"""

from .injector import TRIGGERED_PULSE, LoadInjectorCore, resolve_profile_dir
from .params import LOAD_PARAMS, NODE_NAME, load_load_params
from .profiles import (
    ConstantLoad,
    Profile,
    Pulse,
    PulseTrain,
    Ramp,
    Schedule,
    ScheduleStep,
    load_profile_dir,
    load_profile_file,
    profile_from_dict,
    profile_to_dict,
)

__all__ = [
    "LOAD_PARAMS",
    "NODE_NAME",
    "TRIGGERED_PULSE",
    "ConstantLoad",
    "LoadInjectorCore",
    "Profile",
    "Pulse",
    "PulseTrain",
    "Ramp",
    "Schedule",
    "ScheduleStep",
    "load_load_params",
    "load_profile_dir",
    "load_profile_file",
    "profile_from_dict",
    "profile_to_dict",
    "resolve_profile_dir",
]
