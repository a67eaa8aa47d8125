"""Process environment for anything that starts rclpy: DDS stays on loopback by default.

Fast DDS sends discovery on every interface unless told otherwise. Every project entry point
calls `default_to_localhost()` before `rclpy.init()`, so a user who has not chosen a discovery
range gets `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`; an explicit setting is respected.
"""

import os

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"


def default_to_localhost() -> str:
    """Set the discovery range to LOCALHOST unless the user set one; return the range in force."""
    if not os.environ.get(DISCOVERY_RANGE_VAR):
        os.environ[DISCOVERY_RANGE_VAR] = DEFAULT_DISCOVERY_RANGE
    return os.environ[DISCOVERY_RANGE_VAR]
