"""ROS 2 node adapters (one module per executable)."""
