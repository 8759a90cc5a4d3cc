"""ROS 2 layer: thin nodes around the numerical core (messages in, arrays to the core, messages out).

The nodes behave like any other ROS 2 node: they read ``ROS_DOMAIN_ID`` (unset: domain 0),
``ROS_AUTOMATIC_DISCOVERY_RANGE`` (unset: ``SUBNET``) and ``FASTRTPS_DEFAULT_PROFILES_FILE`` from the
user's environment and never change them. Importing any module of this package changes nothing either.

Keeping DDS on one machine is the job of whoever starts the processes: the test harness
(``test/conftest.py``), ``.ci/run``, the benchmarks and ``robust-planner demo`` call
:func:`confined_env` (or set the same variables themselves) before rclpy creates a context.
"""
from __future__ import annotations

import os
from typing import Mapping

__all__ = ["confined_env", "participant_lease", "FASTDDS_PROFILE", "LOCALHOST_ENV"]

FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds_profile.xml")
"""An optional Fast DDS participant profile: a 3 s lease, so that a killed node leaves the graph within
seconds (Fast DDS's default is 20 s) and a process starved of CPU for a second or two does not. Turn it on
with ``export FASTRTPS_DEFAULT_PROFILES_FILE=$(robust-planner dds-profile)``."""

LOCALHOST_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"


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


def confined_env(env: Mapping[str, str], domain_id: int | None = None, *, keep_user_choice: bool = False,
                 short_lease: bool = False) -> dict[str, str]:
    """A copy of ``env`` for processes that must keep DDS on this machine (tests, CI, benchmarks, the demo).

    Parameters
    ----------
    env : mapping
        The environment to start from (``os.environ``); it is not modified.
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` to set; None keeps the one in ``env`` (unset stays unset: domain 0).
    keep_user_choice : bool
        True (the demo): an explicit ``ROS_AUTOMATIC_DISCOVERY_RANGE`` or ``ROS_DOMAIN_ID`` in ``env`` wins.
        False (the test harness): discovery is ``LOCALHOST`` whatever ``env`` says.
    short_lease : bool
        Also point ``FASTRTPS_DEFAULT_PROFILES_FILE`` at :data:`FASTDDS_PROFILE` unless ``env`` names a profile.
    """
    out = dict(env)
    if keep_user_choice:
        out.setdefault(LOCALHOST_ENV, "LOCALHOST")
        if domain_id is not None:
            out.setdefault("ROS_DOMAIN_ID", str(domain_id))
    else:
        out[LOCALHOST_ENV] = "LOCALHOST"
        if domain_id is not None:
            out["ROS_DOMAIN_ID"] = str(domain_id)
    if short_lease:
        out.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", FASTDDS_PROFILE)
    return out
