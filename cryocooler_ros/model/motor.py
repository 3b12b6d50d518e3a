"""Linear motor and compression piston, eq 1: ``M x'' + D x' + K x = lambda I B - A dP``.

The coil carries ``I(t) = I_a sin(w t)`` at the drive frequency (50 Hz). The gas force ``-A dP`` has a part in phase
with the displacement (the gas spring ``K_gas``) and a part in phase with the velocity (the PV work, an equivalent
damping ``D_gas``); both come from :func:`cryocooler_ros.model.cycle.gas_force_coefficients`. The periodic
solution is ``x(t) = X sin(w t + psi)`` with

``X = lambda B I_a / |K + K_gas - M w^2 + i (D + D_gas) w|``.

Because ``K_gas`` depends on the cold-tip temperature (cold gas is denser: the gas spring softens as the tip cools)
the stroke at a fixed current depends on the cold-tip temperature: the 50 Hz drive is detuned from the mechanical
resonance by a temperature-dependent amount. The mechanical transient (time constant ``2M/(D + D_gas)``, well under
a second) is not resolved: the stroke follows the slow thermal states quasi-statically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MotorResponse", "electrical_power_w", "natural_frequency_hz", "stroke_response"]


@dataclass(frozen=True)
class MotorResponse:
    """Periodic response of eq 1 to a sinusoidal coil current.

    ``stroke_m`` is the displacement amplitude X (m), ``phase_rad`` the lag of x behind the current (rad, in
    [0, pi]), ``force_n`` the motor-force amplitude lambda*B*I (N), ``velocity_m_s`` the velocity amplitude.
    """

    stroke_m: float
    phase_rad: float
    force_n: float
    velocity_m_s: float


def natural_frequency_hz(mass_kg: float, spring_n_per_m: float, gas_spring_n_per_m: float = 0.0) -> float:
    """Undamped resonance ``sqrt((K + K_gas)/M) / 2 pi`` (Hz)."""
    return math.sqrt((spring_n_per_m + gas_spring_n_per_m) / mass_kg) / (2.0 * math.pi)


def stroke_response(
    current_a: float,
    omega_rad_s: float,
    mass_kg: float,
    damping_n_s_per_m: float,
    spring_n_per_m: float,
    force_constant_n_per_a: float,
    gas_spring_n_per_m: float = 0.0,
    gas_damping_n_s_per_m: float = 0.0,
) -> MotorResponse:
    """Steady sinusoidal solution of eq 1 for a coil-current amplitude ``current_a`` (A) at ``omega_rad_s``."""
    force = force_constant_n_per_a * current_a
    real = spring_n_per_m + gas_spring_n_per_m - mass_kg * omega_rad_s**2
    imag = (damping_n_s_per_m + gas_damping_n_s_per_m) * omega_rad_s
    stroke = force / math.hypot(real, imag)
    return MotorResponse(stroke, math.atan2(imag, real), force, stroke * omega_rad_s)


def electrical_power_w(
    current_a: float, resistance_ohm: float, stroke_m: float, omega_rad_s: float, total_damping_n_s_per_m: float
) -> float:
    """Mean electrical input power (W): copper loss ``I_a^2 R / 2`` plus mechanical power ``(D + D_gas) w^2 X^2 / 2``.

    The mechanical part equals the mean of (motor force x velocity) for the periodic solution.
    """
    return 0.5 * current_a**2 * resistance_ohm + 0.5 * total_damping_n_s_per_m * (omega_rad_s * stroke_m) ** 2
