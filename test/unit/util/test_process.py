"""Child processes that die with their parent: a grandchild whose parent is killed goes with it."""
import os
import signal
import subprocess
import sys

import pytest

from conftest import wait_for
from robust_planner.util.process import PARENT_ENV, die_with_parent


@pytest.mark.slow
def test_a_child_that_asked_dies_when_its_parent_is_killed(tmp_path):
    # a middle process starts a sleeper that calls die_with_parent, prints its pid, then is SIGKILLed
    sleeper = ("import sys, time; from robust_planner.util.process import die_with_parent; "
               "assert die_with_parent(); print('armed', flush=True); time.sleep(60)")
    middle = ("import subprocess, sys; p = subprocess.Popen([sys.executable, '-c', sys.argv[1]], stdout=subprocess.PIPE, "
              "text=True); assert p.stdout.readline().strip() == 'armed'; print(p.pid, flush=True); "
              "import time; time.sleep(60)")
    mid = subprocess.Popen([sys.executable, "-c", middle, sleeper], stdout=subprocess.PIPE, text=True)
    child = int(mid.stdout.readline())
    mid.send_signal(signal.SIGKILL)
    mid.wait(10)
    def gone() -> bool:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return True
        return False

    if not wait_for(gone, 10.0):  # a condition, not a fixed sleep
        os.kill(child, signal.SIGKILL)
        raise AssertionError("the child outlived its killed parent")


def test_the_launchers_variable_is_named():
    assert PARENT_ENV == "ROBUST_PLANNER_PARENT_PID" and callable(die_with_parent)
