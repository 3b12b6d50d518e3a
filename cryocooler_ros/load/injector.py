"""The load injector's core: base load, named profiles, the active profile and the requests that change them.

Pure Python (no rclpy): the ``load_injector`` node holds one :class:`LoadInjectorCore`, calls its request methods
from its services with the node's clock time, and publishes ``load_w(now)`` / ``state(now)`` from its timers.

Every request is validated in full before anything changes: a refused request raises :class:`RangeError` or
:class:`ConfigError` with the reason and leaves the output, at every time, exactly as it was. At most one profile
is active; starting a profile or triggering a pulse replaces the active one, ``stop`` returns to the base load.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import share_dir
from ..errors import ConfigError, RangeError
from ..paramspec import validate_params
from .params import LOAD_PARAMS, load_load_params
from .profiles import NS_PER_S, Profile, Pulse, Schedule, check_profile_name, load_profile_dir, to_ns

__all__ = ["TRIGGERED_PULSE", "LoadInjectorCore", "resolve_profile_dir"]

TRIGGERED_PULSE = "triggered_pulse"
"""``active_profile`` reported while a pulse from :meth:`LoadInjectorCore.trigger_pulse` is active."""


def resolve_profile_dir(directory: str) -> Path:
    """``profiles.directory`` as a path: absolute as given, otherwise under the package's ``config/``."""
    path = Path(directory)
    return path if path.is_absolute() else share_dir() / "config" / path


def _check_time(t_s: Any) -> float:
    if isinstance(t_s, bool) or not isinstance(t_s, (int, float)) or not math.isfinite(t_s) or t_s < 0:
        raise RangeError(f"t_s: {t_s!r} is not a finite time >= 0 s")
    return float(t_s)


class LoadInjectorCore:
    """Base load plus at most one active profile, started at an absolute time on the caller's clock.

    Parameters
    ----------
    params : mapping
        Flat dotted parameters of :data:`~cryocooler_ros.load.params.LOAD_PARAMS` (missing ones take defaults).
    profiles : mapping of str to Profile
        The named profiles that :meth:`start_profile` accepts; each is checked against the limits.
    t_s : float
        Start time (s); ``profiles.default`` (if not empty) is started then.
    """

    def __init__(self, params: Mapping[str, Any], profiles: Mapping[str, Profile], t_s: float = 0.0) -> None:
        p = validate_params(params, LOAD_PARAMS, require_all=False, where="load_injector")
        self._base_w: float = p["load.base_load_w"]
        self._max_load_w: float = p["load.max_load_w"]
        self._max_width_s: float = p["load.max_width_s"]
        self.publish_period_s: float = p["publish.period_s"]
        self.state_period_s: float = p["publish.state_period_s"]
        self.default_profile: str = p["profiles.default"]
        if self._base_w > self._max_load_w:
            raise RangeError(
                f"load.base_load_w: {self._base_w!r} W is above load.max_load_w = {self._max_load_w!r} W"
            )
        self._profiles: dict[str, Profile] = {}
        self._active: str = ""
        self._profile: Profile | None = None
        self._start_s: float = 0.0
        for name, profile in profiles.items():
            self.add_profile(name, profile)
        if self.default_profile:
            if self.default_profile not in self._profiles:
                raise ConfigError(
                    f"profiles.default: {self.default_profile!r} is not a known profile; known: "
                    f"{', '.join(sorted(self._profiles)) or 'none'}"
                )
            self.start_profile(self.default_profile, t_s)

    @classmethod
    def from_config(cls, params_path: str | os.PathLike[str] | None = None, t_s: float = 0.0) -> LoadInjectorCore:
        """The injector of a params file (default: the shipped one) with the profiles of its ``profiles.directory``."""
        params = load_load_params(params_path)
        profiles = load_profile_dir(resolve_profile_dir(params["profiles.directory"]))
        return cls(params, profiles, t_s)

    # --- limits ---------------------------------------------------------------------------------------------------

    @property
    def base_load_w(self) -> float:
        """The constant base load (W)."""
        return self._base_w

    @property
    def max_load_w(self) -> float:
        """Highest total load accepted (W)."""
        return self._max_load_w

    @property
    def max_width_s(self) -> float:
        """Longest pulse width accepted (s)."""
        return self._max_width_s

    @property
    def profile_names(self) -> tuple[str, ...]:
        """Names :meth:`start_profile` accepts, sorted."""
        return tuple(sorted(self._profiles))

    def profile(self, name: str) -> Profile:
        """The named profile; :class:`ConfigError` listing the known names if there is none."""
        try:
            return self._profiles[name]
        except (KeyError, TypeError):
            raise ConfigError(
                f"profile {name!r} is unknown; known: {', '.join(self.profile_names) or 'none'}"
            ) from None

    def _check_profile(self, profile: Profile, base_w: float, what: str) -> None:
        if not isinstance(profile, Profile):
            raise ConfigError(f"{what}: expected a load profile, got {type(profile).__name__}")
        if base_w + profile.peak_w > self._max_load_w:
            raise RangeError(
                f"{what}: base {base_w:g} W + peak {profile.peak_w:g} W exceeds load.max_load_w = "
                f"{self._max_load_w:g} W"
            )
        width = profile.pulse_width_s
        if width is not None and width > self._max_width_s:
            raise RangeError(f"{what}: pulse width {width:g} s exceeds load.max_width_s = {self._max_width_s:g} s")

    # --- requests (validated first, then applied) ------------------------------------------------------------------

    def add_profile(self, name: str, profile: Profile) -> None:
        """Register (or replace, if not active) a named profile, checked against the limits."""
        check_profile_name(name)
        self._check_profile(profile, self._base_w, f"profile {name!r}")
        if name == self._active:
            raise ConfigError(f"profile {name!r} is active; stop it before replacing it")
        self._profiles[name] = profile

    def start_profile(self, name: str, t_s: float) -> None:
        """Start the named profile at ``t_s`` (its profile time 0), replacing the active one."""
        t_s = _check_time(t_s)
        profile = self.profile(name)
        self._check_profile(profile, self._base_w, f"profile {name!r}")
        self._active, self._profile, self._start_s = name, profile, t_s

    def trigger_pulse(self, amplitude_w: float, width_s: float, t_s: float) -> None:
        """Start one pulse of ``amplitude_w`` (W) for ``width_s`` (s) at ``t_s``, replacing the active profile."""
        t_s = _check_time(t_s)
        try:
            pulse = Pulse(amplitude_w=amplitude_w, width_s=width_s)
        except (RangeError, ConfigError) as exc:
            raise type(exc)(f"trigger_pulse: {exc}") from None
        self._check_profile(pulse, self._base_w, "trigger_pulse")
        self._active, self._profile, self._start_s = TRIGGERED_PULSE, pulse, t_s

    def stop(self, t_s: float) -> None:
        """End the active profile at ``t_s``: the output is the base load from then on (idempotent)."""
        _check_time(t_s)
        self._active, self._profile, self._start_s = "", None, 0.0

    def set_base_load(self, base_w: float) -> None:
        """Change the base load (W); refused if it would take the active profile above ``load.max_load_w``."""
        spec = next(s for s in LOAD_PARAMS if s.name == "load.base_load_w")
        value = validate_params({spec.name: base_w}, (spec,), where="set_base_load")[spec.name]
        if self._profile is not None:
            self._check_profile(self._profile, value, f"set_base_load (active profile {self._active!r})")
        elif value > self._max_load_w:
            raise RangeError(f"set_base_load: {value:g} W exceeds load.max_load_w = {self._max_load_w:g} W")
        self._base_w = value

    # --- queries ---------------------------------------------------------------------------------------------------

    def _rel_s(self, t_s: float) -> float:
        """Profile time of absolute ``t_s``, computed in whole nanoseconds so edges land exactly."""
        return (to_ns(t_s) - to_ns(self._start_s)) / NS_PER_S

    def load_w(self, t_s: float) -> float:
        """Total load (W) at ``t_s``: the base load plus the active profile (nothing before the profile's start)."""
        if self._profile is None:
            return self._base_w
        return self._profile.load_w(self._rel_s(t_s), self._base_w)

    def next_change_s(self, t_s: float) -> float | None:
        """Absolute time from which the output differs from ``load_w(t_s)`` (``t_s`` while a ramp runs), or None."""
        if self._profile is None:
            return None
        rel = self._profile.next_change_s(self._rel_s(t_s))
        if rel is None:
            return None
        if rel == self._rel_s(t_s):
            return float(t_s)
        return (to_ns(self._start_s) + to_ns(rel)) / NS_PER_S

    def state(self, t_s: float) -> dict[str, Any]:
        """Telemetry snapshot at ``t_s``.

        Keys: ``active_profile`` (``""`` for none, :data:`TRIGGERED_PULSE` for a triggered pulse), ``load_w``,
        ``next_change_s`` (None if none), ``base_load_w``, ``profile_start_s`` (None if none), ``finished`` (the
        active profile has played out), ``detector_mode`` (a schedule's current mode, else None).
        """
        profile = self._profile
        rel = self._rel_s(t_s) if profile is not None else 0.0
        return {
            "active_profile": self._active,
            "load_w": self.load_w(t_s),
            "next_change_s": self.next_change_s(t_s),
            "base_load_w": self._base_w,
            "profile_start_s": self._start_s if profile is not None else None,
            "finished": profile is not None and to_ns(rel) >= to_ns(profile.end_s),
            "detector_mode": profile.mode_at(rel) if isinstance(profile, Schedule) else None,
        }
