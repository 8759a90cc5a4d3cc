"""The product reads the user's ROS environment and never changes it; only the harness confines DDS."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from robust_planner.ros import FASTDDS_PROFILE, confined_env

ROOT = Path(__file__).resolve().parents[3]

IMPORT_ALL = """
import importlib, json, os, pathlib, sys
keys = ('ROS_', 'RMW_', 'FASTRTPS', 'FASTDDS')
before = {k: v for k, v in os.environ.items() if k.startswith(keys)}
failed = []
for p in sorted(pathlib.Path(sys.argv[1], 'robust_planner').rglob('*.py')):
    name = '.'.join(p.relative_to(sys.argv[1]).with_suffix('').parts).removesuffix('.__init__')
    if name.endswith('__main__'):
        continue
    try:
        importlib.import_module(name)
    except Exception as exc:
        failed.append(f'{name}: {exc!r}')
after = {k: v for k, v in os.environ.items() if k.startswith(keys)}
print(json.dumps({'before': before, 'after': after, 'failed': failed, 'n': len(sys.modules)}))
"""


@pytest.mark.slow
@pytest.mark.parametrize("user_env", [
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "0"},
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"},
    {},  # nothing set: domain 0 and SUBNET, as for every ROS 2 node
])
def test_importing_every_module_leaves_the_ros_environment_as_it_was(user_env):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "RMW_", "FASTRTPS", "FASTDDS"))}
    env.update(user_env)
    out = subprocess.run([sys.executable, "-c", IMPORT_ALL, str(ROOT)], env=env, capture_output=True, text=True,
                         timeout=240, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["failed"] == []
    assert got["before"] == got["after"] == user_env


@pytest.mark.parametrize("env, domain, keep, short, expected", [
    # the harness: loopback whatever the user set, the domain it chose
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, 5, False, False,
     {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "5"}),
    ({"ROS_DOMAIN_ID": "9"}, None, False, True,
     {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "9", "FASTRTPS_DEFAULT_PROFILES_FILE": FASTDDS_PROFILE}),
    # the demo: the user's explicit choices win
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "3"}, 150, True, False,
     {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "3"}),
    ({}, 150, True, False, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "150"}),
    # a user's own profile is never replaced
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}, None, True, True,
     {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}),
])
def test_confined_env(env, domain, keep, short, expected):
    original = dict(env)
    assert confined_env(env, domain, keep_user_choice=keep, short_lease=short) == expected
    assert env == original  # a copy: the caller's mapping is untouched


def test_the_profile_is_a_file_with_a_short_lease():
    from robust_planner.ros import participant_lease

    lease, announce = participant_lease()
    assert os.path.isfile(FASTDDS_PROFILE)
    assert lease == pytest.approx(3.0) and 0 < announce < lease
