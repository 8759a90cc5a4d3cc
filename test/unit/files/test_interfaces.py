"""The interface package's files, its generated docs, and the repair of the wheels' CMake include folders."""
import sysconfig

import numpy
import pytest

from robust_planner.errors import ConfigError
from robust_planner.files import interfaces
from robust_planner.files.interfaces import fingerprint, interface_files, markdown, repair_wheel_cmake, source_dir
from robust_planner.files.resources import share_dir


def test_the_generated_pages_are_current():
    """msg_docs/interface_*.md is what the .srv/.action files give (regenerate: python -m
    robust_planner.files.interfaces --write msg_docs)."""
    for f in interface_files():
        if f.suffix in (".srv", ".action"):
            page = share_dir() / "msg_docs" / f"interface_{f.stem}.md"
            assert page.read_text() == markdown(f), f"{page} is stale"


@pytest.mark.parametrize("name, sections", [("PlanMotion.srv", ["Request", "Response"]),
                                            ("Move.action", ["Goal", "Result", "Feedback"])])
def test_every_field_has_a_contract(name, sections):
    f = next(p for p in interface_files() if p.name == name)
    page = markdown(f)
    assert [line[3:] for line in page.splitlines() if line.startswith("## ")] == sections
    rows = [line for line in page.splitlines() if line.startswith("| `")]
    fields = [r for r in rows if "=" not in r.split("|")[2]]  # constants document as a group
    undocumented = [r for r in fields if r.split("|")[3].strip() == ""]
    assert fields and not undocumented, undocumented


def test_a_file_with_a_missing_section_is_refused(tmp_path):
    bad = tmp_path / "Bad.srv"
    bad.write_text("# nothing\nfloat64 x\n")
    with pytest.raises(ConfigError, match=r"Bad.srv: expected 2 sections separated by ---, got 1"):
        markdown(bad)


def test_the_fingerprint_follows_the_files(tmp_path):
    import shutil

    copy = tmp_path / "pkg"
    shutil.copytree(source_dir(), copy)
    before = fingerprint(copy)
    assert before == fingerprint(source_dir())
    (copy / "srv" / "PlanMotion.srv").write_text((copy / "srv" / "PlanMotion.srv").read_text() + "\n# more\n")
    assert fingerprint(copy) != before


def test_missing_include_folders_are_pointed_at_this_interpreter(tmp_path):
    cm = tmp_path / "share" / "sensor_msgs" / "cmake"
    cm.mkdir(parents=True)
    here = tmp_path / "exists"
    here.mkdir()
    f = cm / "export_sensor_msgs__rosidl_generator_pyExport.cmake"
    f.write_text('set_target_properties(x PROPERTIES\n  INTERFACE_INCLUDE_DIRECTORIES '
                 f'"/opt/python/cp311-cp311/include/python3.11;/opt/python/cp311-cp311/lib/python3.11/site-packages/'
                 f'numpy/_core/include;{here};/nowhere/else"\n)\n')
    assert repair_wheel_cmake(tmp_path) == [f]
    dirs = f.read_text().split('"')[1].split(";")
    assert dirs == [sysconfig.get_paths()["include"], numpy.get_include(), str(here), "/nowhere/else"]
    assert repair_wheel_cmake(tmp_path) == []  # nothing left to repair


def test_build_without_cmake_says_so(monkeypatch, tmp_path):
    monkeypatch.setattr(interfaces.shutil, "which", lambda name: None)
    with pytest.raises(ConfigError, match="cmake is not on PATH"):
        interfaces.build(tmp_path)


def test_build_without_ament_says_so(tmp_path):
    with pytest.raises(ConfigError, match=r"no ament_cmake in .*/share"):
        interfaces.build(tmp_path)
