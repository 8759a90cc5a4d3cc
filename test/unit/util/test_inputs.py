"""Input files: only regular files within a size cap are read; anything else is one line naming it."""
import os

import pytest

from robust_planner.errors import ConfigError
from robust_planner.util.inputs import read_text, regular_file


def test_a_regular_file_is_read(tmp_path):
    (tmp_path / "c.yaml").write_text("model: flexible_joint\n")
    assert read_text(tmp_path / "c.yaml", "config", ConfigError) == "model: flexible_joint\n"


@pytest.mark.parametrize("make, match", [
    (lambda d: d / "missing.yaml", "cannot read config: No such file or directory"),
    (lambda d: (d / "folder").mkdir() or d / "folder", "config must be a regular file, but this is a folder"),
    (lambda d: os.mkfifo(d / "pipe") or d / "pipe", r"but this is a FIFO \(named pipe\)"),
    (lambda d: "/dev/null", "but this is a character device"),
])
def test_what_is_not_a_regular_file_is_refused_without_opening_it(tmp_path, make, match):
    with pytest.raises(ConfigError, match=match):
        read_text(make(tmp_path), "config", ConfigError)


def test_a_file_over_the_cap_is_refused(tmp_path):
    (tmp_path / "big.yaml").write_bytes(b"x" * (3 * 2**20))
    with pytest.raises(ConfigError, match=r"big.yaml: config is 3 MiB, more than the 2 MiB read at most"):
        regular_file(tmp_path / "big.yaml", "config", ConfigError, cap=2 * 2**20)


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    (tmp_path / "bin.yaml").write_bytes(b"ok\xff\xfe")
    with pytest.raises(ConfigError, match=r"not a UTF-8 text file \(byte 2 is not UTF-8\)"):
        read_text(tmp_path / "bin.yaml", "config", ConfigError)
