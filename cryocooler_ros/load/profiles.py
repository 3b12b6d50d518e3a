"""Detector heat-load profiles: constant, single pulse, pulse train, ramp and detector-mode schedule.

Every profile is a frozen dataclass, validated on construction, in *profile time*: ``t_s = 0`` is the instant the
profile is started (the injector maps its clock onto this). Before ``t_s = 0`` a profile adds nothing. All powers are
*added* to a base load owned by the caller, so ``load_w(t_s, base_w)`` returns ``base_w`` plus the profile's power.

Edge convention (exact, tested): a pulse starting at ``t0`` with width ``w`` is active for ``t0 <= t < t0 + w``; a
schedule step at ``at_s`` takes effect at ``t == at_s``. Times are compared at ROS time resolution (1 ns, after
rounding to the nearest nanosecond), so a discrete-time node sampling at ``t_k = k * dt`` lands every edge on the
sample at or just after it, whatever the float rounding of ``k * dt``.

``next_change_s(t_s)`` returns the time from which the output will differ from ``load_w(t_s)``: the next edge
(``> t_s``) of a piecewise-constant profile, ``t_s`` itself while a ramp is running (it changes at every sample),
or ``None`` when the output stays constant for ever.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from ..config import read_yaml
from ..errors import ConfigError, RangeError

__all__ = [
    "NS_PER_S",
    "ConstantLoad",
    "Profile",
    "Pulse",
    "PulseTrain",
    "Ramp",
    "Schedule",
    "ScheduleStep",
    "check_profile_name",
    "load_profile_dir",
    "load_profile_file",
    "profile_from_dict",
    "profile_to_dict",
    "to_ns",
]

NS_PER_S = 1_000_000_000
"""ROS time resolution: times are compared after rounding to whole nanoseconds."""


def to_ns(t_s: float) -> int:
    """``t_s`` in whole nanoseconds (round half to even), the resolution at which profile edges are compared."""
    return round(t_s * NS_PER_S)


def _from_ns(t_ns: int) -> float:
    return t_ns / NS_PER_S


def _finite(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False, unit: str = "") -> float:
    """``value`` as a float, checked finite and ``>= lo`` (``> lo`` if ``lo_open``), else :class:`RangeError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    bound = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}") + (f" {unit}" if unit else "")
    if not math.isfinite(value):
        raise RangeError(f"{name}: {value!r} is not finite; allowed {bound or 'any finite value'}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise RangeError(f"{name}: {value!r} is outside the allowed range ({bound})")
    return value


class Profile:
    """Common interface of the load profiles (profile time, powers added to ``base_w``)."""

    TYPE: ClassVar[str] = ""

    def added_w(self, t_s: float) -> float:  # pragma: no cover - abstract
        """The profile's own power at profile time ``t_s`` (W), ``0`` before the start."""
        raise NotImplementedError

    def next_change_s(self, t_s: float) -> float | None:  # pragma: no cover - abstract
        """Time from which the output differs from its value at ``t_s`` (see the module docstring)."""
        raise NotImplementedError

    def load_w(self, t_s: float, base_w: float = 0.0) -> float:
        """Total load at profile time ``t_s``: ``base_w`` plus the profile's power (W)."""
        return base_w + self.added_w(t_s)

    @property
    def end_s(self) -> float:  # pragma: no cover - abstract
        """Profile time from which the output stays constant for ever (s)."""
        raise NotImplementedError

    @property
    def peak_w(self) -> float:  # pragma: no cover - abstract
        """Largest power the profile adds (W), to check against the injector's limit."""
        raise NotImplementedError

    @property
    def pulse_width_s(self) -> float | None:
        """Width of the profile's pulses (s), ``None`` for profiles without pulses."""
        return None


@dataclass(frozen=True)
class ConstantLoad(Profile):
    """A constant extra load ``power_w`` (W) from the start on (``power_w = 0``: the base load alone)."""

    power_w: float
    TYPE: ClassVar[str] = "constant"

    def __post_init__(self) -> None:
        object.__setattr__(self, "power_w", _finite("constant.power_w", self.power_w, lo=0.0, unit="W"))

    def added_w(self, t_s: float) -> float:
        return self.power_w if to_ns(t_s) >= 0 else 0.0

    def next_change_s(self, t_s: float) -> float | None:
        return 0.0 if to_ns(t_s) < 0 and self.power_w != 0.0 else None

    @property
    def end_s(self) -> float:
        return 0.0

    @property
    def peak_w(self) -> float:
        return self.power_w


@dataclass(frozen=True)
class Pulse(Profile):
    """One rectangular pulse of ``amplitude_w`` (W), active for ``start_s <= t < start_s + width_s``."""

    amplitude_w: float
    width_s: float
    start_s: float = 0.0
    TYPE: ClassVar[str] = "pulse"

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude_w", _finite("pulse.amplitude_w", self.amplitude_w, lo=0.0, unit="W"))
        object.__setattr__(self, "width_s", _finite("pulse.width_s", self.width_s, lo=0.0, lo_open=True, unit="s"))
        object.__setattr__(self, "start_s", _finite("pulse.start_s", self.start_s, lo=0.0, unit="s"))
        if to_ns(self.width_s) < 1:
            raise RangeError(f"pulse.width_s: {self.width_s!r} is below the 1 ns time resolution")

    @property
    def _edges_ns(self) -> tuple[int, int]:
        t0 = to_ns(self.start_s)
        return t0, t0 + to_ns(self.width_s)

    def added_w(self, t_s: float) -> float:
        t0, t1 = self._edges_ns
        return self.amplitude_w if t0 <= to_ns(t_s) < t1 else 0.0

    def next_change_s(self, t_s: float) -> float | None:
        if self.amplitude_w == 0.0:
            return None
        t = to_ns(t_s)
        for edge in self._edges_ns:
            if t < edge:
                return _from_ns(edge)
        return None

    @property
    def end_s(self) -> float:
        return _from_ns(self._edges_ns[1])

    @property
    def peak_w(self) -> float:
        return self.amplitude_w

    @property
    def pulse_width_s(self) -> float:
        return self.width_s


@dataclass(frozen=True)
class PulseTrain(Profile):
    """``count`` pulses of ``amplitude_w`` (W) every ``period_s``, the ``k``-th active for
    ``start_s + k*period_s <= t < start_s + k*period_s + width_s``.

    Give exactly one of ``width_s`` or ``duty`` (``width_s = duty * period_s``, ``0 < duty < 1``); after
    construction ``width_s`` always holds the width and ``duty`` the duty cycle.
    """

    amplitude_w: float
    period_s: float
    count: int
    width_s: float | None = None
    duty: float | None = None
    start_s: float = 0.0
    TYPE: ClassVar[str] = "pulse_train"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "amplitude_w", _finite("pulse_train.amplitude_w", self.amplitude_w, lo=0.0, unit="W"))
        set_(self, "period_s", _finite("pulse_train.period_s", self.period_s, lo=0.0, lo_open=True, unit="s"))
        set_(self, "start_s", _finite("pulse_train.start_s", self.start_s, lo=0.0, unit="s"))
        if isinstance(self.count, bool) or not isinstance(self.count, int):
            raise ConfigError(f"pulse_train.count: expected an integer, got {self.count!r}")
        if self.count < 1:
            raise RangeError(f"pulse_train.count: {self.count!r} is outside the allowed range (>= 1)")
        if (self.width_s is None) == (self.duty is None):
            raise ConfigError("pulse_train: give exactly one of width_s or duty")
        if self.duty is not None:
            duty = _finite("pulse_train.duty", self.duty, lo=0.0, lo_open=True)
            set_(self, "width_s", duty * self.period_s)
        width = _finite("pulse_train.width_s", self.width_s, lo=0.0, lo_open=True, unit="s")
        if not 1 <= to_ns(width) < to_ns(self.period_s):
            raise RangeError(
                f"pulse_train.width_s: {width!r} must be at least 1 ns and below period_s = {self.period_s!r} s "
                "(duty strictly between 0 and 1)"
            )
        set_(self, "width_s", width)
        set_(self, "duty", width / self.period_s)

    def _phase(self, t_ns: int) -> tuple[int, int] | None:
        """(pulse index, ns into its period) for ``t_ns``, or ``None`` before the first/after the last period."""
        rel = t_ns - to_ns(self.start_s)
        if rel < 0:
            return None
        k, into = divmod(rel, to_ns(self.period_s))
        return (k, into) if k < self.count else None

    def added_w(self, t_s: float) -> float:
        ph = self._phase(to_ns(t_s))
        return self.amplitude_w if ph is not None and ph[1] < to_ns(self.width_s) else 0.0

    def next_change_s(self, t_s: float) -> float | None:
        if self.amplitude_w == 0.0:
            return None
        t = to_ns(t_s)
        t0, period, width = to_ns(self.start_s), to_ns(self.period_s), to_ns(self.width_s)
        if t < t0:
            return _from_ns(t0)
        k, into = divmod(t - t0, period)
        if k >= self.count:
            return None
        if into < width:
            return _from_ns(t0 + k * period + width)
        return _from_ns(t0 + (k + 1) * period) if k + 1 < self.count else None

    @property
    def end_s(self) -> float:
        return _from_ns(to_ns(self.start_s) + (self.count - 1) * to_ns(self.period_s) + to_ns(self.width_s))

    @property
    def peak_w(self) -> float:
        return self.amplitude_w

    @property
    def pulse_width_s(self) -> float:
        return self.width_s  # type: ignore[return-value]


@dataclass(frozen=True)
class Ramp(Profile):
    """A linear ramp from ``from_w`` to ``to_w`` (W) over ``duration_s`` starting at ``start_s``.

    ``from_w`` is held from the profile's start until ``start_s``, ``to_w`` for ever after the end.
    """

    from_w: float
    to_w: float
    duration_s: float
    start_s: float = 0.0
    TYPE: ClassVar[str] = "ramp"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "from_w", _finite("ramp.from_w", self.from_w, lo=0.0, unit="W"))
        set_(self, "to_w", _finite("ramp.to_w", self.to_w, lo=0.0, unit="W"))
        set_(self, "duration_s", _finite("ramp.duration_s", self.duration_s, lo=0.0, lo_open=True, unit="s"))
        set_(self, "start_s", _finite("ramp.start_s", self.start_s, lo=0.0, unit="s"))
        if to_ns(self.duration_s) < 1:
            raise RangeError(f"ramp.duration_s: {self.duration_s!r} is below the 1 ns time resolution")

    def added_w(self, t_s: float) -> float:
        t = to_ns(t_s)
        t0 = to_ns(self.start_s)
        t1 = t0 + to_ns(self.duration_s)
        if t < 0:
            return 0.0
        if t < t0:
            return self.from_w
        if t >= t1:
            return self.to_w
        frac = (t - t0) / (t1 - t0)
        return self.from_w + (self.to_w - self.from_w) * frac

    def next_change_s(self, t_s: float) -> float | None:
        t = to_ns(t_s)
        t0 = to_ns(self.start_s)
        t1 = t0 + to_ns(self.duration_s)
        if t < 0 and self.from_w != 0.0:
            return 0.0
        if self.from_w == self.to_w:
            return None
        if t < t0:
            return _from_ns(t0)
        if t < t1:
            return t_s  # changing continuously: the next sample differs
        return None

    @property
    def end_s(self) -> float:
        return _from_ns(to_ns(self.start_s) + to_ns(self.duration_s))

    @property
    def peak_w(self) -> float:
        return max(self.from_w, self.to_w)


@dataclass(frozen=True)
class ScheduleStep:
    """From ``at_s`` (profile time, s) on, the detector is in ``mode`` and dissipates ``power_w`` (W)."""

    at_s: float
    mode: str
    power_w: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "at_s", _finite("schedule.steps.at_s", self.at_s, lo=0.0, unit="s"))
        object.__setattr__(self, "power_w", _finite("schedule.steps.power_w", self.power_w, lo=0.0, unit="W"))
        if not isinstance(self.mode, str) or not self.mode.strip():
            raise ConfigError(f"schedule.steps.mode: expected a non-empty mode name, got {self.mode!r}")


@dataclass(frozen=True)
class Schedule(Profile):
    """Detector modes with their power at given times; each step holds until the next, the last for ever.

    Before the first step's ``at_s`` the schedule adds nothing (mode ``None``). Steps must have strictly
    increasing ``at_s`` (compared at 1 ns).
    """

    steps: tuple[ScheduleStep, ...]
    TYPE: ClassVar[str] = "schedule"

    def __post_init__(self) -> None:
        steps = tuple(self.steps)
        if not steps:
            raise ConfigError("schedule.steps: needs at least one step")
        for i, step in enumerate(steps):
            if not isinstance(step, ScheduleStep):
                raise ConfigError(f"schedule.steps[{i}]: expected a ScheduleStep, got {type(step).__name__}")
        times = [to_ns(s.at_s) for s in steps]
        for i in range(1, len(times)):
            if times[i] <= times[i - 1]:
                raise RangeError(
                    f"schedule.steps[{i}].at_s: {steps[i].at_s!r} s must be after the previous step's "
                    f"{steps[i - 1].at_s!r} s"
                )
        object.__setattr__(self, "steps", steps)

    def _index(self, t_ns: int) -> int | None:
        idx = None
        for i, step in enumerate(self.steps):
            if to_ns(step.at_s) <= t_ns:
                idx = i
            else:
                break
        return idx

    def mode_at(self, t_s: float) -> str | None:
        """The detector mode at profile time ``t_s``, ``None`` before the first step."""
        idx = self._index(to_ns(t_s))
        return None if idx is None else self.steps[idx].mode

    def added_w(self, t_s: float) -> float:
        idx = self._index(to_ns(t_s))
        return 0.0 if idx is None else self.steps[idx].power_w

    def next_change_s(self, t_s: float) -> float | None:
        t = to_ns(t_s)
        now = self.added_w(t_s)
        for step in self.steps:
            if to_ns(step.at_s) > t and step.power_w != now:
                return _from_ns(to_ns(step.at_s))
        return None

    @property
    def end_s(self) -> float:
        return self.steps[-1].at_s

    @property
    def peak_w(self) -> float:
        return max(s.power_w for s in self.steps)


# --- YAML / dict form ------------------------------------------------------------------------------------------

_TYPES: dict[str, type[Profile]] = {cls.TYPE: cls for cls in (ConstantLoad, Pulse, PulseTrain, Ramp, Schedule)}
_OPTIONAL: dict[str, frozenset[str]] = {
    "constant": frozenset(),
    "pulse": frozenset({"start_s"}),
    "pulse_train": frozenset({"start_s", "width_s", "duty"}),
    "ramp": frozenset({"start_s"}),
    "schedule": frozenset(),
}
_STEP_KEYS = ("at_s", "mode", "power_w")
_META_KEYS = frozenset({"type", "description"})


def _field_names(cls: type[Profile]) -> list[str]:
    return [f.name for f in fields(cls)]  # type: ignore[arg-type]


def _check_keys(data: Mapping[str, Any], required: set[str], allowed: set[str], where: str) -> None:
    unknown = sorted(str(k) for k in set(data) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    missing = sorted(required - set(data))
    if missing:
        raise ConfigError(f"{where}: missing key(s) {', '.join(missing)}")


def profile_from_dict(data: Any, where: str = "profile") -> Profile:
    """Build a profile from its mapping form, strictly: ``type`` (``constant``, ``pulse``, ``pulse_train``,
    ``ramp``, ``schedule``), optional ``description``, and exactly the type's fields (see the classes).

    A schedule's ``steps`` is a list of ``{at_s, mode, power_w}``. Missing or unknown keys raise
    :class:`ConfigError` naming them (prefixed by ``where``); bad values raise :class:`RangeError`/`ConfigError`.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    kind = data.get("type")
    if kind not in _TYPES:
        raise ConfigError(f"{where}.type: {kind!r} is not one of {', '.join(_TYPES)}")
    if "description" in data and not isinstance(data["description"], str):
        raise ConfigError(f"{where}.description: expected a string")
    cls = _TYPES[kind]
    names = set(_field_names(cls))
    _check_keys(data, names - _OPTIONAL[kind], names | _META_KEYS, where)
    kwargs = {k: v for k, v in data.items() if k not in _META_KEYS}
    try:
        if cls is Schedule:
            raw = kwargs["steps"]
            if not isinstance(raw, list):
                raise ConfigError(f"steps: expected a list, got {type(raw).__name__}")
            steps = []
            for i, item in enumerate(raw):
                if not isinstance(item, Mapping):
                    raise ConfigError(f"steps[{i}]: expected a mapping, got {type(item).__name__}")
                _check_keys(item, set(_STEP_KEYS), set(_STEP_KEYS), f"steps[{i}]")
                steps.append(ScheduleStep(**item))
            return Schedule(tuple(steps))
        return cls(**kwargs)
    except (ConfigError, RangeError) as exc:
        raise type(exc)(f"{where}: {exc}") from None


def profile_to_dict(profile: Profile) -> dict[str, Any]:
    """The mapping form of ``profile`` (round-trips through :func:`profile_from_dict`)."""
    out: dict[str, Any] = {"type": profile.TYPE}
    if isinstance(profile, Schedule):
        out["steps"] = [{"at_s": s.at_s, "mode": s.mode, "power_w": s.power_w} for s in profile.steps]
        return out
    for name in _field_names(type(profile)):
        out[name] = getattr(profile, name)
    if isinstance(profile, PulseTrain):
        out.pop("duty")
    return out


_NAME_RE = re.compile(r"^[a-z0-9_]+$")


def check_profile_name(name: Any, where: str = "profile name") -> str:
    """``name`` if it is a valid profile name (lower-case letters, digits, ``_``), else :class:`ConfigError`."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ConfigError(f"{where}: {name!r} is not a valid profile name (lower-case letters, digits and _)")
    return name


def load_profile_file(path: str | os.PathLike[str]) -> Profile:
    """The profile in one YAML file (the mapping form of :func:`profile_from_dict`), errors naming the file."""
    return profile_from_dict(read_yaml(path), where=str(path))


def load_profile_dir(directory: str | os.PathLike[str]) -> dict[str, Profile]:
    """Every ``<name>.yaml`` in ``directory`` as ``{name: profile}``, sorted by name; any bad file is refused."""
    folder = Path(directory)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: load profile folder not found")
    out: dict[str, Profile] = {}
    for path in sorted(folder.glob("*.yaml")):
        out[check_profile_name(path.stem, f"{path}: file name")] = load_profile_file(path)
    return out
