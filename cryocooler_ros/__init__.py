"""cryocooler_ros: a ROS 2 emulator of a space-borne Stirling cryocooler's control electronics.

The physics (:mod:`cryocooler_ros.model`), control laws (:mod:`cryocooler_ros.control`), telecommand/telemetry
logic (:mod:`cryocooler_ros.tctm`) and load profiles (:mod:`cryocooler_ros.load`) are plain Python with no rclpy
import; the nodes in :mod:`cryocooler_ros.nodes` are thin ROS 2 adapters around them.
"""

__version__ = "0.1.0"
