"""Control laws of the cryocooler electronics: a discrete PI with anti-windup, the 2-DOF set-point filter (paper
eq 11-13), the :class:`CryoController` that combines them, step-response metrics, a closed-loop simulation and the
Table 3 reproduction. Plain Python/numpy: never imports rclpy.
"""

from .controller import COOLING_ACTION, CryoController, Mode, Structure
from .gains import AntiWindup, PIGains
from .pi import PIController
from .setpoint_filter import SetpointFilter

__all__ = [
    "COOLING_ACTION",
    "AntiWindup",
    "CryoController",
    "Mode",
    "PIController",
    "PIGains",
    "SetpointFilter",
    "Structure",
]
