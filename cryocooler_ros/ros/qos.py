"""QoS profiles, named once (STYLE.md: sensor data best-effort, commands reliable, latched state transient-local).

Sensor samples are published reliable (:data:`STREAM`) too: the lock-step clock counts every sample, and a
best-effort subscriber (e.g. a user's tool with ``qos_profile_sensor_data``) still receives from a reliable
publisher.
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: Commands and samples that must not be lost (lock-step, current command, load).
STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Last value for late joiners (mode, set-point, component state).
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Events: reliable, a deep history so a burst is not dropped.
EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
