"""The ROS 2 shell: QoS profiles, parameter declaration from specs, the node main loop and the lock-step clock.

Only this package and :mod:`cryocooler_ros.nodes` import rclpy.
"""
