"""Telecommand / telemetry core of the gateway (pure Python, no rclpy).

``dictionary`` (the one TC/TM/event dictionary), ``verification`` (TC dispatch and verification), ``modes``
(operating modes and their transition table), ``health`` (limit checks with persistence), ``gateway_core`` (all of
it combined, the object the ``tctm_gateway`` node holds), ``script`` (TC scripts) and ``params`` (its parameters).
"""
