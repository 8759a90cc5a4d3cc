"""The demo launcher stopped from outside: SIGINT or SIGTERM (Ctrl-C in a script, timeout, a CI runner) stop
its nodes in order and finalise the bag; SIGKILL (subprocess.run(timeout=...)) leaves nothing running either:
every node it started gets SIGTERM from the kernel when it dies (PR_SET_PDEATHSIG)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration


def _ours(pid):
    """Processes the launcher ``pid`` started (their environment names it), and the planner's solve process."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            env = open(f"/proc/{d}/environ", "rb").read().split(b"\0")
        except OSError:
            continue
        if f"ROBUST_PLANNER_PARENT_PID={pid}".encode() in env:
            out.append(int(d))
    return out


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGKILL, -9)])
def test_a_stopped_demo_leaves_no_process_and_a_finished_bag(tmp_path, sig, code):
    bag = tmp_path / "bag"
    out, err = tmp_path / "out.txt", tmp_path / "err.txt"
    proc = subprocess.Popen([sys.executable, "-m", "robust_planner.cli", "demo", "--bag", str(bag)],
                            stdout=open(out, "w"), stderr=open(err, "w"), cwd=tmp_path)  # noqa: SIM115
    try:
        assert wait_for(lambda: "nominal: plan" in out.read_text() or proc.poll() is not None, 120), \
            out.read_text() + err.read_text()
        started = _ours(proc.pid)
        assert len(started) >= 4, started  # recorder, planner, plant, the planner's solve process
        t0 = time.monotonic()
        proc.send_signal(sig)
        assert proc.wait(30) == code
        assert wait_for(lambda: not _ours(proc.pid), 20), _ours(proc.pid)
        stopped_in = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    text = err.read_text()
    if sig != signal.SIGKILL:
        lines = [x for x in text.splitlines() if x.strip()]
        assert lines == [f"robust-planner: demo stopped by {signal.Signals(sig).name}; its nodes were stopped, "
                         f"the bag {bag} finalised"], text
    assert "Traceback" not in text
    assert stopped_in < 15
    # the recorder finalised the bag in every case: it reads without recovery, every chunk sound
    from robust_planner.bag.reader import BagReader

    r = BagReader(bag)
    assert r.message_count > 100 and r.verify() == []
