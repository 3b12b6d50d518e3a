"""Operating modes of the cooler electronics, their transition table and what each means for the controller.

Modes (the paper's operating scenario: cool down, image at a tight set-point, idle warmer to save power):

========== ================== =============================== ==================================================
mode       controller mode    set-point                       drive
========== ================== =============================== ==================================================
OFF        off                (imaging, reported only)        0 A
COOLDOWN   open_loop          imaging ``setpoint_k``          ``cooldown.current_a`` until the cold tip is within
                                                              ``cooldown.handover_band_k`` above the set-point
                                                              for ``cooldown.handover_persistence`` samples, then
                                                              automatic hand-over to IMAGING
STANDBY    closed_loop        ``standby_setpoint_k`` (warmer) PI
IMAGING    closed_loop        imaging ``setpoint_k``          PI, stability requirement ±``stability_band_k``
OPEN_LOOP  open_loop          (imaging, reported only)        ``open_loop_current_a`` (TC)
SAFE       open_loop          (imaging, reported only)        reduced drive ``safe.current_a``
========== ================== =============================== ==================================================

Commanded transitions (TC ``mode``), row = from, columns allowed = to (a same-mode TC is accepted and changes
nothing):

* OFF       -> COOLDOWN, OPEN_LOOP          (closed loop only after a cool-down)
* COOLDOWN  -> OFF, STANDBY, IMAGING, OPEN_LOOP
* STANDBY   -> OFF, COOLDOWN, IMAGING, OPEN_LOOP
* IMAGING   -> OFF, STANDBY, OPEN_LOOP      (already cold: change ``setpoint_k`` instead of a new cool-down)
* OPEN_LOOP -> OFF, COOLDOWN, STANDBY, IMAGING
* SAFE      -> none by ``mode``; only ``clear_safe`` leaves SAFE, to ``safe.exit_mode`` (OFF or STANDBY)

Automatic transitions: COOLDOWN -> IMAGING (hand-over); any mode but SAFE -> SAFE (a health check whose action is
``safe``, or the ``enter_safe`` TC). The health monitor never moves OFF to SAFE: the drive is already off.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .dictionary import MODES
from .verification import TcRejected

__all__ = ["COMMANDABLE", "MODE_PROFILES", "TRANSITIONS", "ModeMachine", "ModeProfile", "controller_targets_for"]

TRANSITIONS: Mapping[str, tuple[str, ...]] = {
    "OFF": ("COOLDOWN", "OPEN_LOOP"),
    "COOLDOWN": ("OFF", "STANDBY", "IMAGING", "OPEN_LOOP"),
    "STANDBY": ("OFF", "COOLDOWN", "IMAGING", "OPEN_LOOP"),
    "IMAGING": ("OFF", "STANDBY", "OPEN_LOOP"),
    "OPEN_LOOP": ("OFF", "COOLDOWN", "STANDBY", "IMAGING"),
    "SAFE": (),
}
"""Transitions the ``mode`` TC may command, by current mode."""

COMMANDABLE: tuple[str, ...] = ("OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP")
SAFE_EXIT_MODES: tuple[str, ...] = ("OFF", "STANDBY")


@dataclass(frozen=True)
class ModeProfile:
    """What a mode means for the controller: its mode, which set-point it tracks and where the drive comes from.

    ``setpoint`` is ``imaging`` or ``standby``; ``drive`` is ``none``, ``pi``, ``open_loop`` (the TC current),
    ``cooldown`` (``cooldown.current_a``) or ``safe`` (``safe.current_a``).
    """

    controller_mode: str
    setpoint: str
    drive: str
    closed_loop: bool


MODE_PROFILES: Mapping[str, ModeProfile] = {
    "OFF": ModeProfile("off", "imaging", "none", False),
    "COOLDOWN": ModeProfile("open_loop", "imaging", "cooldown", False),
    "STANDBY": ModeProfile("closed_loop", "standby", "pi", True),
    "IMAGING": ModeProfile("closed_loop", "imaging", "pi", True),
    "OPEN_LOOP": ModeProfile("open_loop", "imaging", "open_loop", False),
    "SAFE": ModeProfile("open_loop", "imaging", "safe", False),
}
assert set(TRANSITIONS) == set(MODES) == set(MODE_PROFILES)


def controller_targets_for(mode: str, settings: Mapping[str, Any], cooldown_current_a: float,
                           safe_current_a: float) -> dict[str, Any]:
    """What the controller should be set to in ``mode`` with the TC ``settings`` (values by TC name).

    Returns ``mode`` (off/open_loop/closed_loop), ``setpoint_k``, ``structure``, ``kp``, ``ki``, ``filter_a`` and
    ``open_loop_current_a`` (the drive used when the controller mode is open_loop or off, in A).
    """
    profile = MODE_PROFILES[mode]
    setpoint = settings["standby_setpoint_k"] if profile.setpoint == "standby" else settings["setpoint_k"]
    current = {"none": 0.0, "pi": settings["open_loop_current_a"], "open_loop": settings["open_loop_current_a"],
               "cooldown": cooldown_current_a, "safe": safe_current_a}[profile.drive]
    return {
        "mode": profile.controller_mode,
        "setpoint_k": float(setpoint),
        "structure": settings["controller"],
        "kp": float(settings["kp"]),
        "ki": float(settings["ki"]),
        "filter_a": float(settings["filter_a"]),
        "open_loop_current_a": float(current),
    }


class ModeMachine:
    """The current mode and its history; refuses transitions the table does not allow (changing nothing)."""

    def __init__(self, initial: str = "OFF", safe_exit_mode: str = "OFF", time_s: float = 0.0) -> None:
        if initial not in MODES:
            raise ValueError(f"unknown initial mode {initial!r}; modes: {', '.join(MODES)}")
        if safe_exit_mode not in SAFE_EXIT_MODES:
            raise ValueError(f"safe exit mode {safe_exit_mode!r} is not one of {', '.join(SAFE_EXIT_MODES)}")
        self.mode = initial
        self.previous: str | None = None
        self.since_s = time_s
        self.safe_exit_mode = safe_exit_mode
        self.safe_cause = ""

    @property
    def profile(self) -> ModeProfile:
        """The :class:`ModeProfile` of the current mode."""
        return MODE_PROFILES[self.mode]

    def check_command(self, target: str) -> None:
        """Raise :class:`TcRejected` if the ``mode`` TC may not go from the current mode to ``target``."""
        if target not in COMMANDABLE:
            raise TcRejected(f"mode {target} cannot be commanded (commandable: {', '.join(COMMANDABLE)})")
        if target == self.mode:
            return
        allowed = TRANSITIONS[self.mode]
        if target not in allowed:
            if self.mode == "SAFE":
                raise TcRejected("SAFE is left only by clear_safe")
            raise TcRejected(f"transition {self.mode} -> {target} is not allowed; from {self.mode}: "
                             f"{', '.join(allowed)}")

    def _set(self, new: str, time_s: float) -> tuple[str, str]:
        old = self.mode
        if new != old:
            self.previous, self.mode, self.since_s = old, new, time_s
        return old, new

    def command(self, target: str, time_s: float) -> tuple[str, str]:
        """Apply a checked ``mode`` TC; returns ``(old, new)`` (equal for a same-mode TC)."""
        self.check_command(target)
        return self._set(target, time_s)

    def handover(self, time_s: float) -> tuple[str, str]:
        """Automatic COOLDOWN -> IMAGING."""
        if self.mode != "COOLDOWN":
            raise TcRejected(f"hand-over only from COOLDOWN, not {self.mode}")
        return self._set("IMAGING", time_s)

    def enter_safe(self, cause: str, time_s: float) -> tuple[str, str]:
        """Any mode but SAFE -> SAFE, remembering ``cause``."""
        if self.mode == "SAFE":
            raise TcRejected("already in SAFE")
        self.safe_cause = cause
        return self._set("SAFE", time_s)

    def clear_safe(self, time_s: float) -> tuple[str, str]:
        """SAFE -> the configured exit mode."""
        if self.mode != "SAFE":
            raise TcRejected(f"not in SAFE (mode {self.mode})", "MODE_ERROR")
        self.safe_cause = ""
        return self._set(self.safe_exit_mode, time_s)
