"""The Stirling cryocooler plant model (pure Python/numpy/scipy; no rclpy)."""
