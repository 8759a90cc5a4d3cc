"""Child processes that die with their parent (Linux ``PR_SET_PDEATHSIG``)."""
from __future__ import annotations

import os
import signal

__all__ = ["die_with_parent", "PARENT_ENV", "die_with_launcher"]

PARENT_ENV = "ROBUST_PLANNER_PARENT_PID"
"""Set by the launcher (:func:`robust_planner.ros.launcher.ros_env`) for the nodes it starts: its PID."""


def die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """Have the kernel send ``sig`` to this process when its parent dies; False where that is not possible."""
    try:
        import ctypes

        return ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(sig)) == 0  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return False


def die_with_launcher() -> None:
    """In a node the launcher started (:data:`PARENT_ENV` set): SIGTERM when the launcher dies, however it
    dies (SIGKILL included), so that the node stops cleanly (a recorder finalises its bag). A launcher gone
    already when this runs ends the node at once."""
    parent = os.environ.get(PARENT_ENV, "")
    if not parent.isdigit():
        return
    if die_with_parent(signal.SIGTERM) and os.getppid() != int(parent):
        raise SystemExit(f"{PARENT_ENV}: the launcher (PID {parent}) is gone; not starting")
