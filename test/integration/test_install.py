"""Real installs, as a user makes them: ``colcon build`` in a workspace and ``pip install .`` into a
fresh venv, each run from a directory outside the clone (no editable install, no source tree).

These tests are slow (a venv install, a demo over DDS): marked ``integration``.
"""
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent


def _clean_copy(dest: Path) -> Path:
    """The tracked files of the clone (what a user checks out), without build artefacts."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)
    return dest


def _env(**extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env["PATH"] = f"{VENV_BIN}:{env.get('PATH', '')}"
    env.update(extra)
    return env


@pytest.mark.parametrize("symlink", [False, True], ids=["copy", "symlink-install"])
def test_colcon_build_installs_a_complete_ros2_package(tmp_path, symlink):
    ws = tmp_path / "ws"
    _clean_copy(ws / "src" / "robust_planner")
    # both packages: the node package and the interface package beside it in the repository (README)
    cmd = ["colcon", "build", "--base-paths", "src/robust_planner", "src/robust_planner/robust_planner_interfaces"] + (
        ["--symlink-install"] if symlink else [])
    venv = str(VENV_BIN.parent)  # ament_cmake and rosidl from PyPI live in the venv
    out = subprocess.run(cmd, cwd=ws, env=_env(AMENT_PREFIX_PATH=venv, CMAKE_PREFIX_PATH=venv), capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (ws / "install" / "robust_planner_interfaces" / "share" / "robust_planner_interfaces" / "srv"
            / "PlanMotion.srv").is_file()
    prefix = ws / "install" / "robust_planner"
    for exe in ("planner_node", "plant_node", "recorder_node", "robust-planner"):
        assert os.access(prefix / "lib" / "robust_planner" / exe, os.X_OK), exe
    share = prefix / "share" / "robust_planner"
    for f in ("package.xml", "config/flexible_joint.yaml", "launch/robust_planner.launch.py", "msg_docs/README.md"):
        assert (share / f).is_file(), f
    # Sourced workspace (the user's `source install/setup.bash; ros2 run robust_planner planner_node`),
    # started from a folder outside the clone and the workspace.
    run = tmp_path / "elsewhere"
    run.mkdir()
    where = subprocess.run(["bash", "-c", f". {ws}/install/setup.sh && python -c "
                            "'import robust_planner.bag.reader, robust_planner.files.resources as r, robust_planner as p;"
                            "print(p.__file__); print(r.share_dir())'"],
                           cwd=run, env=_env(), capture_output=True, text=True, timeout=60)
    assert where.returncode == 0, where.stderr
    module_file, share_found = where.stdout.split()
    assert str(ws) in module_file and Path(share_found).resolve() == share.resolve()
    log, plant_log = run / "planner_node.log", run / "plant_node.log"
    nodes = []
    for exe, args, out in (("planner_node", "-p model:=flexible_joint", log), ("plant_node", "-p settle_time:=1.0",
                                                                            plant_log)):
        with open(out, "w") as fh:
            nodes.append(subprocess.Popen(["bash", "-c", f". {ws}/install/setup.sh && exec "
                                           f"{prefix}/lib/robust_planner/{exe} --ros-args {args}"],
                                          cwd=run, env=_env(), stdout=fh, stderr=subprocess.STDOUT,
                                          start_new_session=True))
    try:
        assert wait_for(lambda: "ready: model flexible_joint" in log.read_text(), 60), log.read_text()
        assert "typed interfaces off" not in log.read_text()
        _typed_call_answered(run, f". {ws}/install/setup.sh && exec robust-planner", _env())
        _move_answered(run, f". {ws}/install/setup.sh && exec robust-planner", _env())
    finally:
        for node in nodes:
            node.send_signal(signal.SIGTERM)
        codes = [node.wait(30) for node in nodes]
    assert codes == [0, 0], log.read_text() + plant_log.read_text()


def _typed_call_answered(run: Path, shell_prefix: str, env: dict) -> None:
    """``robust-planner call plan-motion`` from ``run`` (outside the clone), through ``shell_prefix``: the
    installed node serves the typed service, and its answer is the plan asked for."""
    import json

    out = subprocess.run(["bash", "-c", f"{shell_prefix} call plan-motion --start motor=0 --start link=0 --goal "
                          "motor=0.1 --goal link=0.1 --duration 2.5 --json"], cwd=run, env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    answer = json.loads(out.stdout.splitlines()[-1])
    assert answer["success"] and answer["duration"] == 2.5, answer


def _move_answered(run: Path, shell_prefix: str, env: dict) -> None:
    """``robust-planner call move`` from ``run``: the installed node's action plans, the plant executes, and
    the result carries the plant's own residual report."""
    for _ in range(30):  # until the planner has heard the plant
        out = subprocess.run(["bash", "-c", f"{shell_prefix} call move --goal motor=0.05 --goal link=0.05 --duration "
                              "2 --settle 1"], cwd=run, env=env, capture_output=True, text=True, timeout=180)
        if "no /joint_states received yet" not in out.stderr:
            break
    assert out.returncode == 0, out.stdout + out.stderr
    assert "(from plant /diagnostics)" in out.stdout, out.stdout


def test_pip_install_into_a_fresh_venv_runs_the_demo_outside_the_clone(tmp_path):
    src = _clean_copy(tmp_path / "src")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    runtime = (ROOT / "requirements.txt").read_text().split("# Tests")[0]
    (tmp_path / "runtime.txt").write_text(runtime)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    for args in (["-r", str(tmp_path / "runtime.txt")], [str(src)]):
        out = subprocess.run(pip + args, env=_env(), capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
    # the typed interfaces, from the installed copy's share folder, into that venv (README)
    built = subprocess.run([str(venv / "bin" / "robust-planner"), "build-interfaces"], cwd=tmp_path, env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stdout + built.stderr
    run = tmp_path / "elsewhere"
    run.mkdir()
    exe = str(venv / "bin" / "robust-planner")
    env = _env(PATH=f"{venv / 'bin'}:{os.environ.get('PATH', '')}")
    demo = subprocess.run([exe, "demo", "--bag", "demo_bag"], cwd=run, env=env, capture_output=True, text=True,
                          timeout=300)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    assert "robust k" in demo.stdout
    info = subprocess.run([exe, "bag", "info", "demo_bag"], cwd=run, env=env, capture_output=True, text=True,
                          timeout=120)
    assert info.returncode == 0, info.stderr
    assert "/joint_states" in info.stdout and "/planner_node/joint_trajectory" in info.stdout
    site = subprocess.run([str(venv / "bin" / "python"), "-c", "import robust_planner; print(robust_planner.__file__)"],
                          cwd=run, env=env, capture_output=True, text=True, timeout=60).stdout
    assert str(venv) in site  # the installed copy, not the clone
    _installed_nodes_find_each_other_on_domain_0(venv / "bin", run)


def _installed_nodes_find_each_other_on_domain_0(bin_dir: Path, run: Path) -> None:
    """The installed planner_node and plant_node, started as two shells would with no ROS_DOMAIN_ID and no
    parameters, meet on domain 0 and a ``~/plan`` call moves the plant. The test keeps DDS on loopback
    (LOCALHOST), inside a namespace of its own when it can make one, so domain 0 is private to it."""
    from contextlib import nullcontext

    from netns import default_ros_env, hosts

    try:
        ctx = hosts(1)
        host = ctx.__enter__()[0]
    except pytest.skip.Exception:
        ctx, host = nullcontext(), None
    prefix = host.cmd() if host is not None else []
    env = default_ros_env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
                          PATH=f"{bin_dir}:{os.environ.get('PATH', '')}")
    env.pop("PYTHONPATH", None)
    logs = [run / "planner_shell.log", run / "plant_shell.log"]
    commands = [[str(bin_dir / "planner_node")],  # no parameters at all
                [str(bin_dir / "plant_node"), "--ros-args", "-p", "settle_time:=1.0"]]  # a short report wait
    procs = [subprocess.Popen(prefix + cmd, cwd=run, env=env, stdout=open(log, "w"),  # noqa: SIM115
                              stderr=subprocess.STDOUT, start_new_session=True) for cmd, log in zip(commands, logs)]
    try:
        assert wait_for(lambda: "ready:" in logs[0].read_text() and "plant flexible_joint" in logs[1].read_text(), 60)
        assert "on domain 0 (ROS_DOMAIN_ID unset), discovery LOCALHOST" in logs[0].read_text().splitlines()[0]
        for _ in range(60):
            out = subprocess.run(prefix + [str(bin_dir / "robust-planner"), "call", "plan"], cwd=run, env=env,
                                 capture_output=True, text=True, timeout=120)
            if "no /joint_states received yet" not in out.stdout + out.stderr:
                break
        assert out.returncode == 0, out.stdout + out.stderr
        assert wait_for(lambda: "move 1 done (position mode" in logs[1].read_text(), 60), logs[1].read_text()
        assert "typed interfaces off" not in logs[0].read_text()
        _typed_call_answered(run, " ".join(prefix + [str(bin_dir / "robust-planner")]), env)
        _move_answered(run, " ".join(prefix + [str(bin_dir / "robust-planner")]), env)
    finally:
        for proc in procs:
            proc.terminate()
        codes = [proc.wait(30) for proc in procs]
        ctx.__exit__(None, None, None)
    assert codes == [0, 0], [log.read_text() for log in logs]
