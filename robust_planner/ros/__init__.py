"""ROS 2 layer: thin nodes around the numerical core (messages in, arrays to the core, messages out).

Import :func:`isolate_dds` (this module imports no rclpy) before anything loads
rclpy: it keeps DDS discovery on the loopback interface.
"""
from __future__ import annotations

import os
from typing import MutableMapping

__all__ = ["isolate_dds", "dds_settings", "participant_lease", "FASTDDS_PROFILE"]

FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profile.xml")
"""Our default Fast DDS participant profile: a 3 s lease, so that a killed node leaves the graph within
seconds and a process starved of CPU for a second or two does not."""


def participant_lease(path: str = FASTDDS_PROFILE) -> tuple[float, float]:
    """(lease, announcement period) in s of the default participant profile in the Fast DDS XML ``path``."""
    import xml.etree.ElementTree as ET

    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    cfg = ET.parse(path).getroot().find("f:participant/f:rtps/f:builtin/f:discovery_config", ns)
    if cfg is None:
        raise ValueError(f"{path}: no participant discovery_config")

    def seconds(tag: str) -> float:
        node = cfg.find(f"f:{tag}", ns)
        if node is None:
            raise ValueError(f"{path}: no {tag}")
        return float(node.findtext("f:sec", "0", ns)) + float(node.findtext("f:nanosec", "0", ns)) * 1e-9

    return seconds("leaseDuration"), seconds("leaseAnnouncement")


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
