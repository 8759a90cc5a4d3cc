"""Recording and replay across processes over DDS (loopback, own domain): nothing lost, faults, timing."""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration  # separate processes over DDS


rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from robust_planner.bag.cdr import exact  # noqa: E402
from robust_planner.ros.launcher import DEMO_COUNTS, DEMO_NOISE, DEMO_VELOCITY_NOISE  # noqa: E402
from robust_planner.bag.reader import BagReader, header_timeline  # noqa: E402
from robust_planner.bag.recover import recover  # noqa: E402
from robust_planner.bag.writer import BagWriter, default_qos  # noqa: E402
from robust_planner.errors import BagError  # noqa: E402
from robust_planner.ros.launcher import ros_env, start_node, stop_all  # noqa: E402
from bagtools import JS, doctor, mcap_ros2_read, rosbags_read  # noqa: E402

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
CLI = [sys.executable, "-m", "robust_planner.cli"]


@pytest.fixture(scope="module")
def node():
    own = not rclpy.ok()
    if own:
        rclpy.init()
    n = rclpy.create_node("bag_test")
    ex = SingleThreadedExecutor()
    ex.add_node(n)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    yield n
    ex.shutdown(timeout_sec=2.0)
    th.join(5.0)
    n.destroy_node()
    if own:
        rclpy.try_shutdown()




def _recorder(tmp_path, topic, **params):
    out = tmp_path / "bag"
    args = ["-p", f"output:={out}", "-p", f"topics:=[{topic}]"] + sum(
        (["-p", f"{k}:={v}"] for k, v in params.items()), [])
    log = tmp_path / "recorder.log"
    return start_node("recorder_node", args, DOMAIN, log), out, log


def _js(i):
    m = JointState()
    m.header.stamp.sec = i
    m.name = ["motor", "link"]
    m.position = [float(i), 0.25]
    m.velocity = [0.0, -1.0]
    return m


def _on_disk(bag: Path, scratch: Path, topic: str | None = None) -> int:
    """Messages a running recorder has written to ``bag`` so far (on ``topic`` only, if given): its complete
    chunks, read by recovery into a scratch folder under ``scratch`` (the open bag is only read)."""
    dest = Path(tempfile.mkdtemp(dir=scratch)) / "copy"
    try:
        rep = recover(bag, dest)
        return rep.messages if topic is None else rep.per_topic.get(topic, 0)
    except BagError:  # nothing written yet
        return 0
    finally:
        shutil.rmtree(dest.parent, ignore_errors=True)


def _recorded(log: Path) -> int:
    line = next(x for x in log.read_text().splitlines() if "recorded" in x and "messages in" in x)
    return int(line.split("recorded ")[1].split()[0])


def test_every_received_message_is_in_the_bag(node, tmp_path):
    topic = "/bagtest/a/joint_states"
    proc, out, log = _recorder(tmp_path, topic)
    pub = node.create_publisher(JointState, topic, RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() > 0), log.read_text()
    sent = [_js(i) for i in range(400)]
    for m in sent:
        pub.publish(m)
        time.sleep(0.0005)
    # the recorder has every message before it is stopped: its open bag (flushed every 0.5 s) holds them all
    assert wait_for(lambda: _on_disk(out, tmp_path) == 400, 30.0), log.read_text()
    assert stop_all([proc]) == [0]
    assert _recorded(log) == 400
    r = BagReader(out)
    assert r.topics[topic].count == 400 and r.topics[topic].qos[0]["reliability"] == "reliable"
    theirs = rosbags_read(out)
    assert [list(m.position) for _, _, m in theirs] == [list(m.position) for m in sent]
    assert [m.header.stamp.sec for _, _, m in theirs] == list(range(400))
    other = mcap_ros2_read(out / "bag_0.mcap")
    assert [list(d.position) for _, _, d in other] == [list(m.position) for m in sent]
    for _, rec, _ in other:
        assert 0 <= rec.log_time - rec.publish_time < 2e9  # receive time after the publisher's time
    doctor(out / "bag_0.mcap")
    node.destroy_publisher(pub)


def _transit(log: Path) -> str:
    line = next(x for x in log.read_text().splitlines() if "recorded" in x and "messages in" in x)
    return line.rsplit("; ", 1)[1]


@pytest.mark.parametrize("depth", [2000, 1])
def test_a_burst_is_recorded_whole_and_what_the_publisher_dropped_is_counted(node, tmp_path, depth):
    """2000 messages published back to back: a deep reliable writer delivers all, and the stop line says none
    was missed; a depth-1 writer overwrites some before delivery, and received + missed = published (its
    first and last messages always arrive: the first is waited for, the last is never overwritten)."""
    topic = f"/bagtest/burst{depth}/joint_states"
    proc, out, log = _recorder(tmp_path, topic)
    pub = node.create_publisher(JointState, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
    assert wait_for(lambda: pub.get_subscription_count() > 0), log.read_text()
    pub.publish(_js(0))
    assert wait_for(lambda: _on_disk(out, tmp_path) == 1, 30.0), log.read_text()
    for i in range(1, 2001):
        pub.publish(_js(i))
    # the last message is in the flushed bag: everything before it has arrived (the topic delivers in order)
    assert wait_for(lambda: any(m.header.stamp.sec == 2000 for _, _, m in _read_open(out, tmp_path)), 60.0), \
        log.read_text()
    assert stop_all([proc]) == [0], log.read_text()
    n, text = _recorded(log), _transit(log)
    if depth > 1:
        assert n == 2001 and text == "none missed in transit", text
    else:
        missed = int(text.split(f"missed in transit: {topic} ")[1]) if "missed in transit:" in text else 0
        assert n + missed == 2001, (n, text)
    assert [m.header.stamp.sec for _, _, m in rosbags_read(out)][-1] == 2000
    node.destroy_publisher(pub)


def _read_open(bag: Path, scratch: Path):
    """The messages a running recorder has in complete chunks of ``bag`` (a recovered copy, read by rosbags)."""
    dest = Path(tempfile.mkdtemp(dir=scratch)) / "copy"
    try:
        recover(bag, dest)
        return rosbags_read(dest)
    finally:
        shutil.rmtree(dest.parent, ignore_errors=True)


def _flood(pub, stop, counter):
    """1000 messages a second on an absolute schedule (late ones are sent at once, catching up)."""
    t0, i = time.monotonic(), 0
    while not stop.is_set():
        due = int((time.monotonic() - t0) * 1000)
        while i < due:
            pub.publish(_js(i))
            i += 1
            counter[0] = i
        time.sleep(0.0005)


def _record_flood(node, tmp_path, topic, stop_recorder, **params):
    """Record ``topic`` while a thread publishes on it at 1 kHz; stop the recorder mid-flow once its bag holds
    over 100 messages."""
    proc, out, log = _recorder(tmp_path, topic, **params)
    pub = node.create_publisher(JointState, topic, RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() > 0), log.read_text()
    stop, counter = threading.Event(), [0]
    th = threading.Thread(target=_flood, args=(pub, stop, counter))
    th.start()
    try:
        assert wait_for(lambda: _on_disk(out, tmp_path) > 100, 60.0), log.read_text()
        stop_recorder(proc)  # while messages keep coming
        proc.wait(15)
    finally:
        stop.set()
        th.join()
        node.destroy_publisher(pub)
    return proc, out, log, counter


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_mid_run_finalises_the_bag(node, tmp_path, sig):
    topic = f"/bagtest/{sig.name.lower()}/joint_states"
    proc, out, log, counter = _record_flood(node, tmp_path, topic, lambda p: p.send_signal(sig))
    assert proc.returncode == 0, log.read_text()
    n = _recorded(log)
    assert 100 < n <= counter[0]
    assert (out / "metadata.yaml").exists()
    assert BagReader(out).message_count == n == len(rosbags_read(out))
    doctor(out / "bag_0.mcap")


def test_sigkill_then_recover_every_complete_chunk(node, tmp_path):
    topic = "/bagtest/kill/joint_states"
    proc, out, log, counter = _record_flood(node, tmp_path, topic, lambda p: p.kill(), chunk_size=8192)
    assert not (out / "metadata.yaml").exists()
    with pytest.raises(BagError, match="recover"):
        BagReader(out)
    res = subprocess.run(CLI + ["bag", "recover", str(out), "--in-place"], capture_output=True, text=True,
                         env=ros_env(DOMAIN), timeout=60)
    assert res.returncode == 0, res.stderr
    recovered = int(res.stdout.split("recovered ")[1].split()[0])
    assert "file(s) cut short" in res.stdout and (out / "bag_0.mcap.damaged").exists()
    per_chunk = 8192 // 96  # ~85 JointStates per chunk: at most one chunk (and the unflushed tail) is lost
    assert counter[0] - 2 * per_chunk - 50 < recovered <= counter[0]
    theirs = rosbags_read(out)
    assert [int(m.position[0]) for _, _, m in theirs] == list(range(recovered))  # a prefix, nothing skipped
    assert BagReader(out).message_count == recovered
    doctor(out / "bag_0.mcap")


def test_sigkill_at_1khz_loses_at_most_the_flush_period(node, tmp_path):
    """Default chunk size (far more than 4 s of data) and flush_period (0.5 s): after SIGKILL the recovered
    bag holds every message sent up to at most 1 s (plus what was in flight) before the kill."""
    topic = "/bagtest/kill1k/joint_states"
    proc, out, log = _recorder(tmp_path, topic)
    pub = node.create_publisher(JointState, topic, RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() > 0), log.read_text()
    stop, counter = threading.Event(), [0]
    th = threading.Thread(target=_flood, args=(pub, stop, counter))
    t0 = time.monotonic()
    th.start()
    time.sleep(4.0)
    sent, elapsed = counter[0], time.monotonic() - t0
    proc.kill()
    proc.wait(15)
    stop.set()
    th.join()
    node.destroy_publisher(pub)
    rate = sent / elapsed
    rep = __import__("robust_planner.bag.recover", fromlist=["recover"]).recover(out)
    seq = [int(m.position[0]) for _, _, m in rosbags_read(Path(rep.output))]
    # what the kill lost is the tail after the last recovered message; the first messages may precede the
    # recorder's own match of the publisher (volatile: never delivered), which is discovery, not the kill
    assert seq == list(range(seq[0], seq[0] + len(seq))), "a gap inside the recovered bag"
    lost_s = (sent - (seq[-1] + 1)) / rate
    print(f"SIGKILL at {rate:.0f} Hz: sent {sent} before the kill, recovered {seq[0]}..{seq[-1]}, lost {lost_s:.3f} s")
    assert rate > 900 and rep.messages <= counter[0]  # 1 kHz on average (catching up after a stall)
    assert lost_s <= 1.0, (sent, seq[-1], rate)  # the bound: 0.5 s flush period, the rest in flight


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 1 MiB tmpfs, mounted for the test (needs root and mount(8); skipped otherwise)."""
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip() or res.returncode}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _noisy(i, rng):
    m = _js(i)
    m.effort = rng.standard_normal(100).tolist()  # 800 incompressible bytes: the disk fills in about a second
    return m


def test_full_disk_stops_the_recorder_with_one_line_and_a_finished_bag(node, tmp_path, small_tmpfs):
    topic = "/bagtest/full/joint_states"
    out = small_tmpfs / "bag"
    log = tmp_path / "recorder.log"
    proc = start_node("recorder_node", ["-p", f"output:={out}", "-p", f"topics:=[{topic}]",
                                        "-p", "chunk_size:=16384"], DOMAIN, log)
    pub = node.create_publisher(JointState, topic, RELIABLE)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0), log.read_text()
        rng = np.random.default_rng(0)
        i = 0
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            pub.publish(_noisy(i, rng))
            i += 1
            time.sleep(0.0005)
        assert proc.wait(15) == 1, log.read_text()
    finally:
        node.destroy_publisher(pub)
        if proc.poll() is None:
            stop_all([proc])
    text = log.read_text()
    errors = [x for x in text.splitlines() if "Traceback" in x or "write failed" in x]
    assert len(errors) == 1 and "No space left on device" in errors[0] and "finished up to" in errors[0], text
    assert (out / "metadata.yaml").exists() and not list(out.glob(".*reserve"))
    r = BagReader(out)
    assert r.verify() == [] and r.message_count > 500
    theirs = rosbags_read(out)  # an independent reader, and the validator
    secs = [m.header.stamp.sec for _, _, m in theirs]  # in order, each once (a loaded recorder may drop some)
    assert secs == sorted(set(secs)) and len(theirs) == r.message_count
    doctor(out / "bag_0.mcap")


# --- replay -----------------------------------------------------------------------------------------
GAPS_MS = [20, 35, 10, 50, 25, 15, 40, 30] * 3


@pytest.fixture(scope="module")
def timing_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay") / "timing"
    w = BagWriter(folder)
    w.add_topic("/replaytest/joint_states", JS, [default_qos()])
    w.add_topic("/replaytest/joint_trajectory", "trajectory_msgs/msg/JointTrajectory",
                [default_qos(durability="transient_local", depth=1)])
    t = 1_800_000_000_000_000_000
    from rclpy.serialization import serialize_message

    for i, gap in enumerate([0] + GAPS_MS):
        t += gap * 1_000_000
        w.write("/replaytest/joint_states", exact(serialize_message(_js(i)), JS), t)
    traj = JointTrajectory()
    traj.joint_names = ["motor"]
    w.write("/replaytest/joint_trajectory", exact(serialize_message(traj), "trajectory_msgs/msg/JointTrajectory"),
            t + 1_000_000)
    w.close()
    return folder


def _replay(bag, *extra, timeout=60):
    return subprocess.run(CLI + ["replay", str(bag), *extra], capture_output=True, text=True,
                          env=ros_env(DOMAIN), timeout=timeout)


def _replay_gaps(node, bag, rate):
    got: list[tuple[float, bytes]] = []
    # the middleware's receive time of each sample (not when this process's executor got round to it)
    sub = node.create_subscription(JointState, "/replaytest/joint_states",
                                   lambda data, info: got.append((info["received_timestamp"] * 1e-9, data)),
                                   RELIABLE, raw=True)
    try:
        res = _replay(bag, "--rate", str(rate), "--topics", "/replaytest/joint_states",
                      "--wait-for", "/replaytest/joint_states")
        assert res.returncode == 0, res.stderr
        assert "warning" not in res.stderr, res.stderr  # every sample acknowledged before replay ended
        assert wait_for(lambda: len(got) == len(GAPS_MS) + 1, 30.0), len(got)
    finally:
        node.destroy_subscription(sub)
    return np.diff([t for t, _ in got]) * 1e3, [d for _, d in got]


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_the_original_timing(node, timing_bag, rate):
    """Gaps within 5 ms of the originals (divided by the rate).

    This VM's scheduler alone stalls a sleeping Python process by up to ~50 ms
    now and then (a bare sleep loop: p99 lateness 2.5 ms, max 53 ms), so a run
    hit by a stall is repeated, up to five runs, and one run must keep every
    gap within 5 ms (messages are timed on absolute targets: a stall delays
    one or two messages and never drifts).
    """
    want = np.array(GAPS_MS) / rate
    originals = [m.data for m in BagReader(timing_bag).messages(["/replaytest/joint_states"])]
    errors = []
    for _ in range(5):
        gaps, data = _replay_gaps(node, timing_bag, rate)
        assert [exact(d, JS) for d in data] == originals  # the same messages as live, byte for byte
        err = np.abs(gaps - want)
        errors.append(float(err.max()))
        if err.max() <= 5.0:
            break
    assert min(errors) <= 5.0, f"largest gap error per run (ms): {errors}"


LOAD_MESSAGES = 1000  # 10 s at 100 Hz: 1 s at rate 10, one message per ms


@pytest.fixture(scope="module")
def load_bag(tmp_path_factory):
    from rclpy.serialization import serialize_message

    folder = tmp_path_factory.mktemp("replay") / "load"
    w = BagWriter(folder)
    w.add_topic("/replayload/joint_states", JS, [default_qos()])
    for i in range(LOAD_MESSAGES):
        t = 1_800_000_000_000_000_000 + i * 10_000_000
        w.write("/replayload/joint_states", exact(serialize_message(_js(i)), JS), t)
    w.close()
    return folder


@pytest.fixture
def cpu_hogs():
    """Two busy processes, one per core of this machine, for the length of a test."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield hogs
    for h in hogs:
        h.kill()
        h.wait()


@pytest.mark.parametrize("rate, runs, flags", [
    (10.0, 10, ["--wait-for", "/replayload/joint_states"]),
    (10.0, 10, []),  # no flag: replay waits for the subscriber the graph already shows
    (1000.0, 3, ["--wait-for", "/replayload/joint_states"]),
    (1000.0, 3, []),
], ids=["rate10-wait-for", "rate10-no-flag", "burst-wait-for", "burst-no-flag"])
def test_replay_under_cpu_load_loses_nothing(node, load_bag, cpu_hogs, rate, runs, flags):
    """Rate 10 (1 kHz) with both cores busy, 10 runs, and a burst (rate 1000: the whole bag in about
    10 ms): every message arrives, each run, in order, to a subscriber (in this process, not replay's)
    that was running before replay started, with ``--wait-for`` and without any flag.

    The subscription keeps everything (keep-all), so a loss could only be replay's: a burst
    overwriting unacknowledged samples, publishing before the match, or destroying its writers
    before the last samples are acknowledged.
    """
    keep_all = QoSProfile(history=__import__("rclpy").qos.HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE)
    received = []
    for run in range(runs):
        got: list[bytes] = []
        sub = node.create_subscription(JointState, "/replayload/joint_states", got.append, keep_all, raw=True)
        try:
            res = _replay(load_bag, "--rate", str(rate), *flags, timeout=120)
            assert res.returncode == 0, res.stderr
            assert "warning" not in res.stderr, res.stderr
            assert wait_for(lambda: len(got) >= LOAD_MESSAGES, 60.0), (run, len(got))
        finally:
            node.destroy_subscription(sub)
        received.append(len(got))
        from rclpy.serialization import deserialize_message

        assert [deserialize_message(d, JointState).header.stamp.sec for d in got] == list(range(LOAD_MESSAGES))
    assert received == [LOAD_MESSAGES] * runs


def test_replay_remap_offset_and_clock(node, timing_bag):
    got, clocks, traj = [], [], []
    from rosgraph_msgs.msg import Clock

    subs = [node.create_subscription(JointState, "/replaytest/remapped", got.append, RELIABLE),
            node.create_subscription(Clock, "/clock", clocks.append, 10),
            node.create_subscription(JointTrajectory, "/replaytest/controller/joint_trajectory", traj.append,
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                durability=DurabilityPolicy.TRANSIENT_LOCAL))]
    skip_ms = sum(GAPS_MS[:8]) + 1  # past the first 9 messages
    res = _replay(timing_bag, "--remap", "/replaytest/joint_states:=/replaytest/remapped",
                  "--remap", "/replaytest/joint_trajectory:=/replaytest/controller/joint_trajectory",
                  "--start-offset", str(skip_ms / 1e3), "--clock", "200",
                  "--wait-for", "/replaytest/remapped", "--wait-for", "/replaytest/controller/joint_trajectory",
                  "--wait-for", "/clock")
    assert res.returncode == 0, res.stderr
    assert wait_for(lambda: len(got) == len(GAPS_MS) + 1 - 9 and traj, 30.0), (len(got), len(traj))
    assert [m.header.stamp.sec for m in got] == list(range(9, len(GAPS_MS) + 1))
    assert list(traj[0].joint_names) == ["motor"]
    stamps = [c.clock.sec + c.clock.nanosec * 1e-9 for c in clocks]
    assert len(stamps) > 20 and stamps == sorted(stamps)
    assert stamps[0] >= 1_800_000_000 + skip_ms / 1e3 - 1e-6
    for s in subs:
        node.destroy_subscription(s)


@pytest.mark.parametrize("extra, match", [
    (["--topics", "/nope"], "unknown topic '/nope'"),
    (["--rate", "0"], "--rate must be in [0.001, 1000]"),
    (["--remap", "/a"], "--remap expects FROM:=TO"),
    (["--wait-for", "/nope"], "--wait-for /nope: not a topic this replay publishes"),
    (["--wait-for", "/replaytest/joint_states=0"], "N must be an integer in [1, 1000]"),
    (["--wait-for", "bad name!"], "--wait-for expects TOPIC or TOPIC=N"),
    (["--wait-for", "/replaytest/joint_trajectory=3", "--wait-timeout", "0.3"],
     "timed out after 0.3 s waiting for subscribers: /replaytest/joint_trajectory has 0 of 3"),
    (["--ack-timeout", "-1"], "--ack-timeout must be in [0, 3600]"),
])
def test_replay_bad_input(timing_bag, extra, match):
    res = _replay(timing_bag, *extra)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and match in res.stderr, res.stderr


def test_replay_missing_bag(tmp_path):
    res = _replay(tmp_path / "missing")
    assert res.returncode == 2 and "no such bag" in res.stderr and res.stderr.count("\n") == 1


# --- the demo's own bag -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo") / "session"
    env = ros_env(DOMAIN)
    res = subprocess.run(CLI + ["demo", "--bag", str(folder), "--settle", "4"], capture_output=True, text=True,
                         env=env, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    return folder, res.stdout


def test_demo_bag_is_valid_and_read_by_both_readers(demo_bag):
    folder, _ = demo_bag
    summary = doctor(folder / "session_0.mcap")
    ours = BagReader(folder)
    theirs = rosbags_read(folder)
    other = mcap_ros2_read(folder / "session_0.mcap")
    assert summary["messages"] == ours.message_count == len(theirs) == len(other)
    assert {t for t, _, _ in theirs} >= {"/joint_states", "/planner_node/joint_trajectory",
                                         "/planner_node/planned_states", "/diagnostics", "/parameter_events",
                                         "/clock"}
    for (topic, t, a), (ch, rec, b) in zip(theirs, other):
        assert (topic, t) == (ch.topic, rec.log_time)
        if topic == "/joint_states":
            assert list(a.position) == list(b.position) and list(a.name) == list(b.name)
        if topic == "/planner_node/joint_trajectory":
            assert [list(p.positions) for p in a.points] == [list(p.positions) for p in b.points]


def test_offline_report_recomputes_the_plants_numbers(demo_bag, tmp_path):
    folder, stdout = demo_bag
    out = tmp_path / "report"
    res = subprocess.run(CLI + ["report", str(folder), "--out", str(out), "--settle", "4"], capture_output=True,
                         text=True, env=ros_env(DOMAIN), timeout=120)
    assert res.returncode == 0, res.stderr
    data = json.loads((out / "report.json").read_text())
    moves = data["moves"]
    # labelled as the demo's table labels them: the third started in motion (no reset before it); the fourth
    # is the worst case over the interval the demo identified
    seen = [(m["plan"], m.get("plan_id"), m["params"].get("k")) for m in moves]  # what a failure shows
    assert [m["plan"] for m in moves][:3] == ["nominal", "robust k", "robust k*"], (seen, stdout[-3000:])
    assert moves[3]["plan"].startswith("robust k="), (seen, stdout[-3000:])
    assert [m["params"]["k"] for m in moves] == [1.3] * 4
    # the bag holds what the sensors measured (2 000 counts per revolution, 1e-4 rad of noise), the plant's
    # report the true state: they agree to two counts and six sigmas in p2p, and in energy to a few per cent
    # plus the sensor's floor, the energy that its errors alone carry. The noise (1e-4 rad) is far below a count
    # (3.1e-3 rad), so it hardly dithers: a plant that has settled reads as a fixed count, and the deflection
    # q2 - q1 can read one count (plus six sigmas) off for the whole window, (1/2) k (quantum + 6 sigma_q)^2 in
    # the spring; the velocities' noise adds (1/2) sum_j J_j sigma_v^2 (J = 1, k = 1.3). A CI run measured
    # 6.7e-6 J for a plant that reported 3.7e-7 J: one count of deflection, 6.4e-6 J.
    quantum = 2 * math.pi / DEMO_COUNTS
    floor = 0.5 * 2 * DEMO_VELOCITY_NOISE**2 + 0.5 * 1.3 * (quantum + 6 * DEMO_NOISE)**2
    for m in moves:
        reported = m["plant_reported"]
        assert m["peak_to_peak"]["link"] == pytest.approx(float(reported["peak_to_peak.link"]),
                                                          abs=2 * quantum + 6 * DEMO_NOISE)
        want = float(reported["residual_energy"])
        assert abs(m["residual_energy"] - want) <= 5e-2 * want + floor, (m["plan"], m["residual_energy"], want)
        assert m["peak_effort"] <= 2.5 + 1e-3
    # the robust plan vibrates far less than the nominal one on the k = 1.3 plant: the true p2p is a quarter
    # (1.45e-2 against 5.35e-2 rad), the energy a twentieth; the measured p2p carries up to two counts more
    nominal, robust = moves[0], moves[1]
    assert robust["residual_energy"] < nominal["residual_energy"] / 5, (robust, nominal)
    assert robust["peak_to_peak"]["link"] < nominal["peak_to_peak"]["link"] / 3 + 2 * quantum, (robust, nominal)
    for i in (1, 2, 3, 4):
        assert (out / f"move_{i}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_bag_is_on_the_simulated_timeline(demo_bag):
    """/joint_states at exactly 100 Hz of plant time, and log times (recorded on /clock) on the stamps' timeline."""
    folder, _ = demo_bag
    stamps, logs = header_timeline(folder, "/joint_states")
    np.testing.assert_allclose(np.diff(stamps), 0.01, rtol=0, atol=1e-9)
    lag = logs - stamps
    # a log time is the last /clock the recorder took (the plant publishes it every 10 ms of plant time, in
    # the same step as a sample); the two topics arrive in either order, so a typical lag is 0 or one
    # /clock period, 10 ms: that is the log time's resolution (a 1e-9 s margin for the float sums)
    assert np.median(np.abs(lag)) <= 0.010 + 1e-9, np.percentile(lag, [1, 50, 99])
    assert (logs[-1] - logs[0]) == pytest.approx(stamps[-1] - stamps[0], rel=0.01)


def test_report_of_a_bag_whose_recorder_started_late(node, tmp_path):
    """The recorder joins after a plan was published and executed: moves are paired with their own reports."""
    from robust_planner.files.resources import config_file
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import _wait_for_recorder

    procs = [start_node("planner_node", ["--params-file", str(config_file("flexible_joint.yaml")),
                                         "-p", "publish_effort:=true", "-p", "effort_limit:=2.5",
                                         "-p", "start_from:=parameter"], DOMAIN, tmp_path / "planner.log"),
             start_node("plant_node", ["-p", "mode:=torque", "-p", "model_parameters.k:=1.3", "-p", "settle_time:=3.0",
                                       "-p", "use_sim_time:=true", "-p", "start_positions:=[0.1]"], DOMAIN,
                        tmp_path / "plant.log")]
    client = PlannerClient()
    recorder = []
    try:
        assert client._params.wait_for_service(timeout_sec=60.0)
        # the plant's report is volatile: be matched to its /diagnostics before the (fast, sim-time) move
        assert wait_for(lambda: client.node.count_publishers("/diagnostics") >= 2, 60.0)
        assert client.set_parameters({"robust_parameters": "", "duration": "2.0"})[0]
        ok, first = client.plan()
        assert ok, first
        client.wait_report(1, timeout=60.0)
        out = tmp_path / "late"
        recorder = [start_node("recorder_node", ["-p", f"output:={out}", "-p", "use_sim_time:=true"], DOMAIN,
                               tmp_path / "recorder.log")]
        _wait_for_recorder(client.node, ["/joint_states", "/diagnostics", "/planner_node/joint_trajectory"])
        # a subscription seen by the client is not yet matched by the planner's writer: the latched plan (depth 1)
        # would be replaced by the next one before it reached the recorder. Its flushed bag holds it first.
        assert wait_for(lambda: _on_disk(out, tmp_path, "/planner_node/joint_trajectory") >= 1, 60.0), \
            (tmp_path / "recorder.log").read_text()
        assert client.set_parameters({"robust_parameters": "k", "duration": "3.75", "start_positions": [0.0],
                                      "goal_positions": [0.1]})[0]
        ok, second = client.plan()
        assert ok, second
        rep2 = client.wait_report(2, timeout=60.0)
    finally:
        client.close()
        stop_all(procs)
        stop_all(recorder)
    res = subprocess.run(CLI + ["report", str(out), "--out", str(tmp_path / "rep"), "--settle", "3"],
                         capture_output=True, text=True, env=ros_env(DOMAIN), timeout=120)
    assert res.returncode == 0, res.stderr
    print(res.stdout)  # the report table, for the record
    moves = json.loads((tmp_path / "rep" / "report.json").read_text())["moves"]
    # the latched first plan arrives first, but nothing in the bag says what it was: it is not called "nominal"
    # (the second starts while the plant still vibrates from the first: starred, as the demo's table does)
    assert [m["plan"] for m in moves] == ["unknown plan", "robust k*"]
    assert "plant_reported" not in moves[0]  # its report came before the recording
    robust = moves[1]
    assert robust["peak_to_peak"]["link"] == pytest.approx(float(rep2["peak_to_peak.link"]), rel=2e-2)
