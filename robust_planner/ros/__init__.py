"""ROS 2 layer: thin nodes around the numerical core (messages in, arrays to the core, messages out).

Import :func:`isolate_dds` (this module imports no rclpy) before anything loads
rclpy: it keeps DDS discovery on the loopback interface.
"""
from __future__ import annotations

import os
from typing import MutableMapping

__all__ = ["isolate_dds", "dds_settings", "FASTDDS_PROFILE"]

FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profile.xml")
"""Our default Fast DDS participant profile: a 0.8 s lease, so that a killed node leaves the graph at once."""


def isolate_dds(domain_id: int | None = None) -> None:
    """Keep DDS on this machine: localhost discovery and a domain id; a short participant lease.

    Must run before rclpy is imported. ``domain_id`` overrides ``ROS_DOMAIN_ID``;
    otherwise an existing value is kept and 0 is never used implicitly.
    """
    dds_settings(os.environ, domain_id)


def dds_settings(env: MutableMapping[str, str], domain_id: int | None = None) -> None:
    """Put :func:`isolate_dds`'s settings into ``env`` (this process's environment, or a child's)."""
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if os.path.exists(FASTDDS_PROFILE):  # a user's own profile file wins
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", FASTDDS_PROFILE)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    else:
        env.setdefault("ROS_DOMAIN_ID", str(50 + os.getpid() % 100))
