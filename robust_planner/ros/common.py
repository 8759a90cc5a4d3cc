"""Pieces shared by the nodes: the Jazzy spin idiom and descriptor ranges."""
from __future__ import annotations

import sys
from typing import Callable

from . import isolate_dds

isolate_dds()

import rclpy  # noqa: E402
from rcl_interfaces.msg import FloatingPointRange  # noqa: E402
from rclpy.node import Node  # noqa: E402

__all__ = ["fp_range", "run_node"]


def fp_range(lo: float, hi: float) -> list[FloatingPointRange]:
    """``floating_point_range`` of a ParameterDescriptor: ``[lo, hi]``, any step."""
    return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]


def run_node(factory: Callable[[], Node], argv: list[str] | None = None) -> None:
    """``rclpy.init()``, then ``try: spin`` and ``finally: destroy_node(); try_shutdown()``.

    SIGINT and SIGTERM end the spin; the node is destroyed before the context.
    """
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:
        # SIGTERM shuts the context down from the signal handler; if that lands while the
        # executor builds its wait set, rclpy raises RCLError instead of ExternalShutdownException.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
