"""``robust-planner dds-profile``: the path of the project's optional Fast DDS profile (a 3 s lease)."""
from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """The ``dds-profile`` subcommand's arguments (none)."""
    sub.add_parser("dds-profile", help="print the path of the optional Fast DDS profile with a 3 s participant "
                                       "lease; turn it on with export FASTRTPS_DEFAULT_PROFILES_FILE=$(robust-planner "
                                       "dds-profile)",
                   description="Print the path of the project's Fast DDS profile: a 3 s participant lease (Fast "
                               "DDS's default: 20 s), so that a killed node leaves the graph within seconds. Nothing "
                               "uses it unless you export FASTRTPS_DEFAULT_PROFILES_FILE with this path.")


def run(args: argparse.Namespace) -> int:
    from ..ros import FASTDDS_PROFILE

    print(FASTDDS_PROFILE)
    return 0
