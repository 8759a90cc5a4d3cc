"""ROS 2 layer: thin nodes around the numerical core (messages in, arrays to the core, messages out).

Import :func:`isolate_dds` (this module imports no rclpy) before anything loads
rclpy: it keeps DDS discovery on the loopback interface.
"""
from __future__ import annotations

import os

__all__ = ["isolate_dds", "FASTDDS_PROFILE"]

FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profile.xml")
"""Our default Fast DDS participant profile: a 0.8 s lease, so that a killed node leaves the graph at once."""


def isolate_dds(domain_id: int | None = None) -> None:
    """Keep DDS on this machine: localhost discovery and a domain id; a short participant lease.

    Must run before rclpy is imported. ``domain_id`` overrides ``ROS_DOMAIN_ID``;
    otherwise an existing value is kept and 0 is never used implicitly.
    """
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if os.path.exists(FASTDDS_PROFILE):  # a user's own profile file wins
        os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", FASTDDS_PROFILE)
    if domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    else:
        os.environ.setdefault("ROS_DOMAIN_ID", str(50 + os.getpid() % 100))
