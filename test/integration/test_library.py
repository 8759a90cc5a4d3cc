"""Motion libraries end to end: the shipped example through the command line from another folder, a run
killed with SIGKILL and resumed, the same entries on a real Ray cluster (started here, in a network
namespace with only its loopback, two CPUs, its own temp dir and ports; stopped afterwards), and a planner
node answering from the library."""
import json
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "flexible_joint_library.yaml"
CLI = [sys.executable, "-m", "robust_planner.cli"]
RAY = str(Path(sys.executable).with_name("ray"))
ENTRIES = 36  # 12 moves x 3 payloads


def _run(args, cwd, env=None, timeout=900):
    return subprocess.run(CLI + args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _index(out):
    return json.loads((Path(out) / "index.json").read_text())


def _consistent(out):
    """Every index row's files exist, and its result file says what the row says."""
    index = _index(out)
    for r in index["entries"]:
        for f in ("plan", "csv"):
            assert r[f] is None or (Path(out) / r[f]).is_file(), r
        result = json.loads((Path(out) / "entries" / f"{r['key']}.json").read_text())
        assert {k: result[k] for k in ("success", "tf", "cost")} == {k: r[k] for k in ("success", "tf", "cost")}
    return index


@pytest.fixture(scope="module")
def pool_library(tmp_path_factory):
    """The shipped example planned by the local pool (2 workers), from a folder that is not the clone."""
    d = tmp_path_factory.mktemp("pool")
    res = _run(["library", str(EXAMPLE), "--out", "lib", "--workers", "2"], cwd=d)
    assert res.returncode == 0, res.stdout + res.stderr
    return d / "lib", res


def test_the_example_plans_every_entry(pool_library):
    out, res = pool_library
    index = _consistent(out)
    assert index["counts"] == {"planned": ENTRIES, "failed": 0, "pending": 0}
    assert f"{ENTRIES} entries, {ENTRIES} planned now, 0 already there, 0 failed" in res.stdout
    rows = {r["name"]: r for r in index["entries"]}
    # a heavier payload takes longer under the same limit; the move back is the move there, mirrored
    assert rows["home>pick/light"]["tf"] < rows["home>pick/nominal"]["tf"] < rows["home>pick/heavy"]["tf"]
    assert rows["pick>home/heavy"]["tf"] == pytest.approx(rows["home>pick/heavy"]["tf"], rel=1e-6)
    assert all(r["peak_effort"] <= 2.5 + 1e-6 for r in rows.values())
    assert "| home>pick/light | planned |" in (out / "summary.md").read_text()


def test_a_second_run_plans_nothing(pool_library, tmp_path):
    out, _ = pool_library
    before = (out / "index.json").read_text()
    res = _run(["library", str(EXAMPLE), "--out", str(out)], cwd=tmp_path)
    assert res.returncode == 0 and f"0 planned now, {ENTRIES} already there" in res.stdout, res.stdout + res.stderr
    assert (out / "index.json").read_text() == before


def test_a_killed_run_resumes_without_planning_twice_or_losing(tmp_path):
    out = tmp_path / "lib"
    p = subprocess.Popen(CLI + ["library", str(EXAMPLE), "--out", str(out), "--workers", "2"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        def halfway():
            try:
                return _index(out)["counts"]["planned"] >= ENTRIES // 3
            except (OSError, ValueError, KeyError):
                return False

        assert wait_for(halfway, 600), p.stderr.read() if p.poll() is not None else "no progress"
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the CLI and its pool workers, mid-solve
        p.wait()
    first = _consistent(out)
    finished = {r["key"]: json.loads((out / "entries" / f"{r['key']}.json").read_text())["run"]["id"]
                for r in first["entries"]}
    assert 0 < len(finished) < ENTRIES
    res = _run(["library", str(EXAMPLE), "--out", str(out)], cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    n = len(set(finished) | {json.loads(f.read_text())["key"] for f in (out / "entries").glob("*.json")
                            if not f.name.endswith(".plan.json")})
    assert f"{ENTRIES - len(finished)} planned now, {len(finished)} already there" in res.stdout, res.stdout
    second = _consistent(out)
    assert second["counts"] == {"planned": ENTRIES, "failed": 0, "pending": 0} and n == ENTRIES
    for key, run_id in finished.items():  # not planned again: still the first run's
        assert json.loads((out / "entries" / f"{key}.json").read_text())["run"]["id"] == run_id


def _ray(host, temp, env, *args):
    return subprocess.run(host.cmd(RAY, *args), env=env, capture_output=True, text=True, timeout=180)


def test_a_ray_cluster_gives_the_same_rows_as_the_pool(pool_library, tmp_path):
    from netns import hosts

    out, _ = pool_library
    temp = Path("/tmp") / f"rp_ray_{secrets.token_hex(4)}"  # Ray's socket paths must stay short
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0"}
    port = 46379
    with hosts(1) as (host,):
        started = _ray(host, temp, env, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                       "--num-cpus=2", f"--temp-dir={temp}", "--include-dashboard=false", "--disable-usage-stats",
                       "--object-store-memory=200000000")
        try:
            assert started.returncode == 0, started.stdout + started.stderr
            listening = subprocess.run(host.cmd("ss", "-ltnH"), capture_output=True, text=True, timeout=30).stdout
            bound = {line.split()[3].rsplit(":", 1)[0].strip("[]") for line in listening.splitlines()}
            assert bound <= {"127.0.0.1", "::ffff:127.0.0.1"}, listening  # loopback only
            res = subprocess.run(host.cmd(*CLI, "library", str(EXAMPLE), "--out", str(tmp_path / "ray"),
                                          "--address", f"127.0.0.1:{port}"),
                                 cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
            assert res.returncode == 0 and "Ray cluster" in res.stdout, res.stdout + res.stderr[-3000:]
        finally:
            stopped = _ray(host, temp, env, "stop", "--force")
    left = subprocess.run(["pgrep", "-f", str(temp)], capture_output=True, text=True)
    assert left.stdout == "", f"Ray processes left: {left.stdout} ({stopped.stdout[-500:]})"
    pool, ray = _index(out)["entries"], _index(tmp_path / "ray")["entries"]
    diff = [(a["name"], k) for a, b in zip(pool, ray) for k in a if a[k] != b.get(k)]
    assert len(pool) == len(ray) and not diff, diff[:5]  # the same rows, bit for bit (no timing in a row)
    for r in pool[:6]:
        a, b = (json.loads((d / r["plan"]).read_text()) for d in (out, tmp_path / "ray"))
        assert (a["t"], a["states"], a["inputs"]) == (b["t"], b["states"], b["inputs"])
        assert (out / r["csv"]).read_bytes() == (tmp_path / "ray" / r["csv"]).read_bytes()


def test_a_planner_node_answers_from_the_library(pool_library, tmp_path):
    from robust_planner.ros.launcher import ros_env, start_node, stop_all

    out, _ = pool_library
    domain = int(os.environ["ROS_DOMAIN_ID"])
    node = start_node("planner_node", ["--params-file", str(ROOT / "config" / "flexible_joint.yaml"),
                                       "-p", f"library:={out}", "-p", "robust_parameters:=k", "-p", "duration:=auto",
                                       "-p", "effort_limit:=2.5", "-p", "model_parameters.J2:=0.8",
                                       "-p", "start_positions:=[0.1]"], domain, tmp_path / "planner.log")
    plant = start_node("plant_node", ["-p", "start_positions:=[0.1]", "-p", "model_parameters.J2:=0.8"], domain,
                       tmp_path / "plant.log")  # at rest at the pick station: the measured start decides
    env = ros_env(domain)
    try:
        def call(goal):
            r = subprocess.run(CLI + ["call", "plan-motion", "--goal", f"motor={goal}", "--goal", f"link={goal}",
                                      "--duration", "0", "--json", "--timeout", "60"],
                               env=env, capture_output=True, text=True, timeout=120)
            return r, (json.loads(r.stdout.splitlines()[-1]) if r.stdout.strip() else None)

        deadline = time.monotonic() + 120
        while True:  # the node's first seconds: it may not serve yet, nor have heard the plant
            r, answer = call(0.0)
            if (answer is not None and "no /joint_states" not in answer["message"]) or time.monotonic() > deadline:
                break
        assert r.returncode == 0, r.stdout + r.stderr + (tmp_path / "planner.log").read_text()
        assert "from library entry pick>home/light" in answer["message"], answer["message"]
        rows = {x["name"]: x for x in _index(out)["entries"]}
        assert answer["duration"] == pytest.approx(rows["pick>home/light"]["tf"], rel=1e-12)
        r, answer = call(0.05)  # no station there: planned online
        assert r.returncode == 0 and "library" not in answer["message"], answer
    finally:
        stop_all([node, plant])
    assert "library" in (tmp_path / "planner.log").read_text()
