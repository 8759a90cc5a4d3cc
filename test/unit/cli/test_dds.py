"""`robust-planner dds-profile`: the path of the optional short-lease Fast DDS profile."""
from pathlib import Path

from conftest import run_cli


def test_dds_profile_prints_the_short_lease_profile(capsys):
    rc, out, _ = run_cli(capsys, "dds-profile")
    path = Path(out.strip())
    assert rc == 0 and path.is_file() and path.suffix == ".xml"
    text = path.read_text()
    assert "<leaseDuration>" in text and "<sec>3</sec>" in text
