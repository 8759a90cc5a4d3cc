"""Shared fixtures. DDS isolation is set before anything can import rclpy."""
import os

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
# the derived-code cache of this test session (shared with the processes the tests start), not the user's
if "ROBUST_PLANNER_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["ROBUST_PLANNER_CACHE_DIR"] = tempfile.mkdtemp(prefix="robust-planner-cache-")
from robust_planner.ros import confined_env  # noqa: E402 - imports no rclpy

# The harness, not the product, keeps DDS here: loopback discovery, the domain above, and the project's
# Fast DDS profile (a short lease), for this process and every process the tests start.
os.environ.update(confined_env(os.environ, short_lease=True))

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from robust_planner.models import get_model  # noqa: E402
from robust_planner.methods.planning import plan, PlanOptions, PlanRequest  # noqa: E402

COLD = PlanOptions(warm_start=False)
"""The session's shared plans are planned cold: the same plans whatever ran before them in the process (a warm
start from an earlier plan moves a plan by rounding, and tests compare such plans to 1e-12)."""

FJ_START = [0.1, 0.1, 0.0, 0.0]
FJ_GOAL = [0.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="session")
def fj():
    return get_model("flexible_joint")


@pytest.fixture(scope="session")
def ms():
    return get_model("mass_spring")


@pytest.fixture(scope="session")
def paper_iv(fj):
    """The four plans of paper section IV."""
    return {
        "nominal": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0, options=COLD)),
        "nominal_constrained": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0, effort_limit=2.5, options=COLD)),
        "robust": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), options=COLD)),
        "robust_constrained": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, options=COLD)),
    }


@pytest.fixture(scope="session")
def paper_iii(ms):
    return {
        "nominal": plan(PlanRequest(ms, [1.0, 0.0], [0.0, 0.0], 2.0, options=COLD)),
        "robust": plan(PlanRequest(ms, [1.0, 0.0], [0.0, 0.0], 2.0, ("k",), options=COLD)),
    }


def run_cli(capsys, *argv):
    """``robust-planner ARGV...`` in this process: its exit code, stdout and stderr (capsys captures them)."""
    from robust_planner.cli import main

    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def wait_for(pred, timeout=30.0):
    """Poll ``pred`` every 20 ms until it is true (True) or ``timeout`` s pass (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc): a node's solve process, for instance."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out


def running_child(pid: int) -> int | None:
    """A child of ``pid`` that is running (state R), e.g. a node's solve process at work; None when none is."""
    for c in children(pid):
        try:
            if open(f"/proc/{c}/stat").read().rsplit(")", 1)[1].split()[0] == "R":
                return c
        except OSError:
            pass
    return None


def call_service(client, srv_type, name, request, timeout=30.0):
    """One call of service ``name`` from ``client`` (a PlannerClient) with a client of its own, deep QoS
    (every answer of a busy service reaches it), destroyed afterwards: the response."""
    from robust_planner.ros.qos import SERVICE_QOS

    c = client.node.create_client(srv_type, name, qos_profile=SERVICE_QOS)
    try:
        return client._call(c, request, timeout)
    finally:
        client.node.destroy_client(c)


def listen_for_trajectories(client, log):
    """Subscribe ``client`` (a PlannerClient) to the planner's latched JointTrajectory and wait for the planner's
    services (``log``: its log file, shown when it never comes up): the list the messages arrive in."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    got: list = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", got.append, qos)
    assert client._params.wait_for_service(timeout_sec=60.0), log.read_text() if log.exists() else "no log"
    return got


def pytest_collection_modifyitems(config, items):
    """Everything in test/integration/ runs across processes or installs (DDS graphs, colcon, a fresh venv,
    solve processes): marked ``integration``, so that ``scripts/test.sh --unit`` leaves it out."""
    for item in items:
        if "/integration/" in str(item.fspath):
            item.add_marker(pytest.mark.integration)


@pytest.fixture
def corrupt_bag(tmp_path):
    """A bag of 2000 messages in small chunks, for the tests that damage it."""
    from bagtools import write_bag

    folder = tmp_path / "bad"
    write_bag(folder, 2000, chunk_size=4096)
    return folder


@pytest.fixture(scope="module")
def robust_plan(tmp_path_factory):
    """The paper's robust plan through the command line, with its CSV and plot (once per test module)."""
    from robust_planner.cli import main

    d = tmp_path_factory.mktemp("cli")
    fj = str(Path(__file__).resolve().parents[1] / "config" / "flexible_joint.yaml")
    rc = main(["plan", fj, "--robust", "k", "--duration", "3.75", "--effort-limit", "2.5",
               "--out", str(d / "plan.json"), "--csv", str(d / "plan.csv"), "--plot", str(d / "plan.png")])
    assert rc == 0
    return d


def two_masses(weights=()):
    """Two unit masses on rails, each driven by its own input (x'' = u1, y'' = u2): a two-axis oracle."""
    import sympy as sp

    from robust_planner.models.base import Joint, Model

    x, y, vx, vy, u1, u2 = sp.symbols("x y vx vy u1 u2", real=True)
    return Model(name="two_masses", states=(x, y, vx, vy), state_units=("m", "m", "m/s", "m/s"),
                 inputs=(u1, u2), input_units=("N", "N"), params=(), nominal=(), param_units=(),
                 f=sp.Matrix([vx, vy, u1, u2]), joints=(Joint("a", "x", "vx", True), Joint("b", "y", "vy", True)),
                 effort_input=("u1", "u2"), energy=(vx**2 + vy**2) / 2, input_weights=weights)
