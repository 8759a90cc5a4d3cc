"""Start and stop the nodes as separate processes on an isolated DDS domain (no ``ros2 launch`` here).

``robust-planner demo`` starts the recorder, the planner and a plant whose
stiffness is 30 % above the planner's model, executes a nominal move and
then a robust one, prints the residual vibration of each side by side and
stops everything with SIGTERM (the recorder last, so the bag holds the whole
session and is finalised).
"""
from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from ..files.resources import config_file
from ..util.process import PARENT_ENV
from ..errors import PlannerError
from ..analysis.identify import identify, move_data
from ..models import get_model
from ..analysis.report import move_label
from ..analysis.report import MOTION_NOTE
from . import confined_env
from .client import PlannerClient
from .capture import Capture
from .qos import SERVICE_QOS


__all__ = ["ros_env", "start_node", "stop_all", "demo"]


def ros_env(domain_id: int | None) -> dict[str, str]:
    """Environment of a child process: this process's, with ``ROS_DOMAIN_ID`` = ``domain_id`` (None: as it is).

    Discovery range and Fast DDS profile are inherited: confining DDS is the caller's choice
    (the test harness, the demo), made in its own environment.
    """

    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env[PARENT_ENV] = str(os.getpid())  # the node stops (SIGTERM) when this process dies, however it dies
    return env


def start_node(module: str, ros_args: Sequence[str], domain_id: int | None, log: Path | None = None) -> subprocess.Popen:
    """Start ``robust_planner.ros.<module>`` as ``ros2 run`` would, with ``--ros-args ros_args``."""
    cmd = [sys.executable, "-m", f"robust_planner.ros.{module}", "--ros-args", *ros_args]
    out = open(log, "w") if log else subprocess.DEVNULL  # noqa: SIM115 - closed with the process
    return subprocess.Popen(cmd, env=ros_env(domain_id), stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop_all(procs: Sequence[subprocess.Popen], timeout: float = 10.0) -> list[int | None]:
    """SIGTERM every process, wait, SIGKILL what is left; return exit codes."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return [p.returncode for p in procs]


def _wait_for_recorder(node, topics: Sequence[str], timeout: float = 30.0,
                       proc: subprocess.Popen | None = None, log: Path | None = None) -> None:
    """Block until ``recorder_node`` subscribes to every topic of ``topics`` (nothing of the session is lost);
    a recorder process ``proc`` that exits meanwhile ends the wait at once, with the last line of its ``log``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            lines = log.read_text(errors="replace").strip().splitlines() if log and log.is_file() else []
            raise RuntimeError(f"recorder_node exited with code {proc.returncode} before it subscribed to "
                               f"{', '.join(topics)}" + (f": {lines[-1].strip()}" if lines else ""))
        missing = [t for t in topics if not any(i.node_name == "recorder_node"
                                                for i in node.get_subscriptions_info_by_topic(t))]
        if not missing:
            return
        time.sleep(0.05)
    raise TimeoutError(f"recorder_node did not subscribe to {', '.join(missing)} within {timeout:g} s")


class _RestWatch:
    """Counts /joint_states samples at rest at ``q`` since :meth:`arm` (a measured start after a reset)."""

    def __init__(self, node, q: float, samples: int = 3, tol: float = 0.0, vtol: float = 0.0) -> None:
        """``tol``, ``vtol``: how far a measured position may be from ``q``, a velocity from 0 (the sensor's
        quantum and noise)."""
        from sensor_msgs.msg import JointState
        import threading

        self._q, self._need, self._count, self._tol, self._vtol = q, samples, 0, tol + 1e-12, vtol + 1e-300
        self._cv = threading.Condition()
        node.create_subscription(JointState, "/joint_states", self._on, 100)

    def _on(self, msg) -> None:
        rest = all(abs(p - self._q) < self._tol for p in msg.position) and \
            all(abs(v) < self._vtol for v in msg.velocity)
        with self._cv:
            self._count = self._count + 1 if rest else 0
            self._cv.notify_all()

    def arm(self) -> None:
        with self._cv:
            self._count = 0

    def wait(self, timeout: float) -> None:
        with self._cv:
            if not self._cv.wait_for(lambda: self._count >= self._need, timeout):
                raise TimeoutError(f"the plant did not report rest at {self._q:g} within {timeout:g} s of its reset")


DEMO_MOVES = [(True, {"robust_parameters": "", "duration": "2.0", "goal_positions": [0.0]}),
              (True, {"robust_parameters": "k", "duration": "3.75", "goal_positions": [0.0]}),
              (False, {"robust_parameters": "k", "duration": "3.75", "goal_positions": [0.1]})]
"""The demo's moves: (from rest after a reset, planner parameters); each is labelled as the report labels it
(:func:`robust_planner.analysis.report.move_label`). Every plan starts from the measured
state; the first two start at rest, for a fair nominal-against-robust comparison; the third starts where the
second ended, still vibrating, with no reset, and goes back up to 0.1 rad."""


DEMO_COUNTS, DEMO_NOISE, DEMO_VELOCITY_NOISE = 2000, 1e-4, 1e-3
"""The demo plant's encoder (counts per revolution), position noise (rad) and velocity noise (rad/s: a drive's
speed is a filtered difference of its encoder counts, never exact)."""
REST_TOL, REST_VTOL = math.pi / DEMO_COUNTS + 6 * DEMO_NOISE, 6 * DEMO_VELOCITY_NOISE
"""(rad, rad/s) A measured state this close to the reset state is at rest (half a count, six sigmas)."""
IDENTIFY_COVERAGE = 0.99


def _identified_move(client: Any, capture: Any, report_timeout: float) -> tuple[str, dict[str, str]] | None:
    """Identify k from the moves so far, then plan the worst case over its interval from rest and run it."""
    from std_srvs.srv import Trigger


    model = get_model("flexible_joint")
    count = len(client.reports)
    try:
        data = [move_data(model, mv, 5.0) for mv in capture.moves(list(client.reports))]
        found = identify(model, data, ["k"], None, IDENTIFY_COVERAGE)
    except PlannerError as exc:
        print(f"  identification failed: {exc}")
        return None
    k = found.estimates[0]
    print(f"  identified from {len(data)} moves: k = {k.value:.7g}, {k.coverage:.0%} interval [{k.lo:.7g}, "
          f"{k.hi:.7g}] ({found.seconds:.1f} s)")
    reset = client.node.create_client(Trigger, "/plant_node/reset", qos_profile=SERVICE_QOS)
    at_rest = _RestWatch(client.node, 0.1, tol=REST_TOL, vtol=REST_VTOL)
    at_rest.arm()
    client._call(reset, Trigger.Request(), 30.0)
    at_rest.wait(30.0)
    half = max(0.5 * (k.hi - k.lo), 1e-6 * abs(k.value))  # a range of some width, whatever the data
    terms = f"k={k.value - half:.9g}:{k.value + half:.9g}"
    ok, reason = client.set_parameters({"robust_parameters": terms, "duration": "3.75", "goal_positions": [0.0],
                                        "model_parameters.k": float(k.value)}, timeout=30.0)
    if not ok:
        raise RuntimeError(f"parameters rejected: {reason}")
    ok, message = client.plan_when_measured(30.0)
    if not ok:
        raise RuntimeError(f"worst-case plan over the identified interval failed: {message}")
    print(f"  worst case {terms}: {message}")
    return f"worst {k.value:.4g}", client.wait_report(count + 1, timeout=report_timeout)


def _pick_domain(domain_id: int | None) -> int | None:
    """The demo's ROS domain: the argument, else ROS_DOMAIN_ID (checked), else a random private one."""
    if domain_id is not None:
        return domain_id
    env_domain = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env_domain:
        if not env_domain.isdigit() or not 0 <= int(env_domain) <= 232:
            print(f"robust-planner: error: ROS_DOMAIN_ID must be a number in 0..232, got {env_domain!r}",
                  file=sys.stderr)
            return None
        return int(env_domain)  # the user's choice, still localhost-only
    domain = random.randint(120, 200)
    print(f"demo: ROS_DOMAIN_ID is not set, so the demo uses a private domain, {domain} "
          f"(export ROS_DOMAIN_ID to choose one)", flush=True)
    return domain


def _demo_nodes(mode: str, true_k: float, settle: float, sim: str, recording: bool, domain: int,
                log_dir: Path) -> list[subprocess.Popen]:
    """The planner and the plant of the demo."""
    return [
        # effort only for the torque-mode plant (an effort-interface controller); a position-interface
        # controller rejects trajectories that carry effort. Plans start from the measured state, for a
        # start 1 s after the measurement (predicted forward, stamped).
        start_node("planner_node", ["--params-file", str(config_file("flexible_joint.yaml")),
                                    "-p", f"publish_effort:={'true' if mode == 'torque' else 'false'}",
                                    "-p", "effort_limit:=2.5", "-p", "start_from:=measured",
                                    "-p", "start_delay:=1.0"], domain, log_dir / "planner_node.log"),
        start_node("plant_node", ["-p", f"model_parameters.k:={true_k}", "-p", f"mode:={mode}",
                                  # a measured plant: 2 000 counts per revolution, 1e-4 rad of position noise
                                  "-p", f"encoder_counts:={DEMO_COUNTS}", "-p", f"position_noise:={DEMO_NOISE}",
                                  "-p", f"velocity_noise:={DEMO_VELOCITY_NOISE}",
                                  "-p", f"settle_time:={settle}", "-p", "start_positions:=[0.1]",
                                  "-p", f"use_sim_time:={sim}",
                                  # a recorder on sim time logs receive times: keep the plant within its pace
                                  "-p", f"max_real_time_factor:={3.0 if recording else 0.0}"],
                   domain, log_dir / "plant_node.log"),
    ]


def _run_moves(client: Any, report_timeout: float, settle: float) -> list[tuple[str, dict[str, str]]]:
    """Each of :data:`DEMO_MOVES`: reset (when from rest), then the move through the action ``~/move`` (the
    planner's parameters unchanged), or, without the typed interfaces, parameters and ``~/plan``; the row is
    the plant's report of it."""
    from std_srvs.srv import Trigger

    from .typed import available

    reset = client.node.create_client(Trigger, "/plant_node/reset", qos_profile=SERVICE_QOS)
    at_rest = _RestWatch(client.node, 0.1, tol=REST_TOL, vtol=REST_VTOL)
    rows = []
    for i, (from_rest, params) in enumerate(DEMO_MOVES, start=1):
        label = move_label(str(params["robust_parameters"]), from_rest)
        if from_rest:
            at_rest.arm()
            client._call(reset, Trigger.Request(), 30.0)  # at rest at 0.1 rad
            at_rest.wait(30.0)  # the planner plans from a measurement taken after the reset
        if available():  # no interface package: the parameters and ~/plan
            message = _plan_by_parameters(client, label, params)
        else:
            message = _move_by_action(client, label, params, settle, report_timeout)
        print(f"  {label}: {message}")
        rows.append((label, client.wait_report(i, timeout=report_timeout)))
    return rows


def _plan_by_parameters(client: Any, label: str, params: dict[str, Any]) -> str:
    ok, reason = client.set_parameters(params, timeout=30.0)
    if not ok:
        raise RuntimeError(f"parameters rejected: {reason}")
    ok, message = client.plan_when_measured(30.0)
    if not ok:
        raise RuntimeError(f"{label} plan failed: {message}")
    return str(message)


def _move_by_action(client: Any, label: str, params: dict[str, Any], settle: float, timeout: float) -> str:
    """One demo move through ``~/move``: planned, executed and followed to the plant's report."""
    from robust_planner_interfaces.action import Move
    from sensor_msgs.msg import JointState

    goal = Move.Goal(goal=JointState(name=["motor", "link"], position=[float(params["goal_positions"][0])] * 2),
                     duration=float(params["duration"]), robust_parameters=str(params["robust_parameters"]) or "none",
                     effort_limit=math.nan, settle_time=settle)
    deadline = time.monotonic() + 30.0
    while True:  # the planner may not have heard the plant's /joint_states yet
        _, result = client.move(goal, timeout + 60.0)
        if result is None:
            raise RuntimeError(f"{label}: the move was rejected")
        if result.success or not result.message.startswith("plan refused:") or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    if not result.success:
        raise RuntimeError(f"{label} move failed: {result.message}")
    return f"{result.message} (through ~/move: residual from {result.residual_source})"


def _print_rows(rows: list[tuple[str, dict[str, str]]], true_k: float, settle: float, codes: list) -> None:
    head = f"{'move':>4}  {'plan':<12} {'tf (s)':>7} {'peak |u|':>9} {'p2p motor (rad)':>16} {'p2p link (rad)':>15} {'energy (J)':>11}"
    print()
    print(f"residual vibration on the k = {true_k} plant, {settle:g} s after the move:")
    print(head)
    print("-" * len(head))
    for i, (label, r) in enumerate(rows, start=1):
        print(f"{i:>4}  {label:<12} {float(r['duration']):>7.3f} {float(r['peak_effort']):>9.4f} "
              f"{float(r['peak_to_peak.motor']):>16.5f} {float(r['peak_to_peak.link']):>15.5f} "
              f"{float(r['residual_energy']):>11.3e}")
    if len(rows) >= 2:
        ratio = float(rows[0][1]["peak_to_peak.link"]) / max(float(rows[1][1]["peak_to_peak.link"]), 1e-300)
        print(f"from rest, the robust plan leaves {ratio:.1f}x less link vibration than the nominal one; "
              f"nodes stopped (exit codes {codes})")
    if any(label.endswith("*") for label, _ in rows):
        print(MOTION_NOTE + "; planned from the measured state, back to 0.1 rad, with no reset")


class _Stopped(Exception):
    """SIGINT or SIGTERM reached the demo: it stops its nodes in order and exits 128 + the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_stopped(signum: int, _frame: Any) -> None:
    # the first signal stops the demo; later ones are ignored while it stops its nodes
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise _Stopped(signum)


def demo(mode: str = "torque", true_k: float = 1.3, settle: float = 10.0, sim_time: bool = True,
         log_dir: Path | None = None, domain_id: int | None = None, bag: Path | None = None) -> int:
    """Run the demo; ``bag`` is the recording's folder (None: no recorder).

    SIGINT or SIGTERM stop it at any point: the planner and the plant first, then the recorder (its bag
    finalised), one line on stderr, exit 130 or 143. Its nodes also stop (SIGTERM) if it is killed.
    """
    old = {s: signal.signal(s, _raise_stopped) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _demo(mode, true_k, settle, sim_time, log_dir, domain_id, bag)
    except _Stopped as stop:
        name = signal.Signals(stop.signum).name
        print(f"robust-planner: demo stopped by {name}; its nodes were stopped"
              + (f", the bag {bag} finalised" if bag is not None and bag.exists() else ""), file=sys.stderr)
        return 128 + stop.signum
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _demo(mode: str, true_k: float, settle: float, sim_time: bool, log_dir: Path | None, domain_id: int | None,
          bag: Path | None) -> int:
    domain = _pick_domain(domain_id)
    if domain is None:
        return 2
    # the demo is a self-contained job: loopback discovery unless the user chose a range

    os.environ.update(confined_env(os.environ, domain, keep_user_choice=True))
    log_dir = log_dir or Path(os.environ.get("TMPDIR", "/tmp")) / f"robust_planner_demo_{domain}"
    log_dir.mkdir(parents=True, exist_ok=True)
    sim = "true" if sim_time else "false"
    if bag is not None:
        if bag.exists():
            print(f"robust-planner: error: {bag} already exists; refusing to overwrite it", file=sys.stderr)
            return 2
        bag.parent.mkdir(parents=True, exist_ok=True)


    client = PlannerClient(handle_signals=False)  # the demo's own handler stops it, in order
    recorder: list[subprocess.Popen] = []
    procs: list[subprocess.Popen] = []
    try:
        recorder_log = log_dir / "recorder_node.log"
        if bag is not None:
            # on simulated time the bag's log times are /clock times, as with `ros2 bag record --use-sim-time`
            recorder = [start_node("recorder_node", ["-p", f"output:={bag}", "-p", f"use_sim_time:={sim}"],
                                   domain, recorder_log)]
            # subscribed to /parameter_events before the other nodes declare theirs
            _wait_for_recorder(client.node, ["/parameter_events"], proc=recorder[0], log=recorder_log)
        procs = _demo_nodes(mode, true_k, settle, sim, bool(recorder), domain, log_dir)
        if recorder:
            _wait_for_recorder(client.node, ["/joint_states", "/diagnostics", "/planner_node/joint_trajectory",
                                             "/planner_node/planned_states", "/parameter_events"], proc=recorder[0],
                               log=recorder_log)
        print(f"demo on ROS_DOMAIN_ID={domain} ({os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} discovery): planner assumes k = 1.0, plant has k = {true_k}, "
              f"{mode} mode, |u| <= 2.5 N m; logs in {log_dir}")
        capture = Capture(client.node)
        rows = _run_moves(client, 120.0 if sim_time else 60.0 + settle, settle)
        row = _identified_move(client, capture, 120.0 if sim_time else 60.0 + settle)
        rows += [row] if row is not None else []
    except (RuntimeError, TimeoutError) as exc:
        print(f"robust-planner: demo failed: {exc} (see {log_dir})", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # stopping is not interrupted
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        client.close()
        codes = stop_all(procs)
        time.sleep(0.5)  # the last /joint_states and /diagnostics reach the recorder
        codes += stop_all(recorder)
    _print_rows(rows, true_k, settle, codes)
    if bag is not None:
        print(f"session recorded in {bag} (offline report: robust-planner report {bag} --out DIR)")
    return 0
