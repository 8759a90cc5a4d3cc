"""The package's shared files (config, launch, msg_docs) at run time: from this checkout here (an installed copy
is tested from outside the clone in test/integration/test_install.py)."""
import pytest

from robust_planner.errors import ConfigError
from robust_planner.files.resources import PACKAGE, config_file, share_dir


def test_the_share_folder_has_the_configs_and_the_launch_file():
    share = share_dir()
    assert (share / "config" / "flexible_joint.yaml").is_file() and (share / "launch").is_dir()
    assert config_file("flexible_joint.yaml") == share / "config" / "flexible_joint.yaml"


def test_a_config_that_is_not_shipped_is_named():
    with pytest.raises(ConfigError, match=f"no such config file shipped with {PACKAGE}"):
        config_file("no_such_machine.yaml")
