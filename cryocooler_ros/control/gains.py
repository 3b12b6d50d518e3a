"""PI gains as a frozen, validated value and the anti-windup strategy enum."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from ..errors import RangeError

__all__ = ["AntiWindup", "PIGains"]


class AntiWindup(Enum):
    """How the integrator behaves while the output is saturated."""

    NONE = "none"
    """Plain integration (the integrator winds up; for comparison only)."""
    BACK_CALCULATION = "back_calculation"
    """Integrator driven back by (saturated − unsaturated output) / tracking time constant."""
    CONDITIONAL = "conditional"
    """Conditional integration (clamping): no integration while saturated and the error pushes further out."""

    @classmethod
    def parse(cls, name: str | AntiWindup) -> AntiWindup:
        """The strategy named ``name``; the error message lists the valid names."""
        if isinstance(name, cls):
            return name
        for member in cls:
            if member.value == name:
                return member
        valid = ", ".join(m.value for m in cls)
        raise RangeError(f"anti-windup strategy {name!r} is not one of {valid}")


@dataclass(frozen=True)
class PIGains:
    """Gains of the PI law ``u = Kp·e + ∫ Ki·e dt`` (paper eq 12 with ``Ki = Kp/τi``).

    Parameters
    ----------
    kp : float
        Proportional gain, drive units per kelvin (≥ 0).
    ki : float
        Integral gain, drive units per kelvin-second (≥ 0); ``Ki = Kp/τi``.
    """

    kp: float
    ki: float

    def validate(self) -> PIGains:
        """Return ``self`` if both gains are finite and non-negative; otherwise raise :class:`RangeError` saying why."""
        for name, value in (("kp", self.kp), ("ki", self.ki)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise RangeError(f"gain {name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise RangeError(f"gain {name}: {value!r} is not finite; allowed [0, inf)")
            if value < 0:
                raise RangeError(f"gain {name}: {value!r} is negative; allowed [0, inf)")
        return self

    @property
    def integral_time_s(self) -> float:
        """τi = Kp/Ki in seconds (inf when Ki = 0)."""
        return math.inf if self.ki == 0 else self.kp / self.ki
