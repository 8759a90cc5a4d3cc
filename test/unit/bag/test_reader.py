"""The bag reader: checked against metadata.yaml, one recording per folder, the merge of its files."""
import os
import shutil
from pathlib import Path
import pytest
from robust_planner.bag.reader import BagReader
from robust_planner.bag.recover import recover
from robust_planner.cli import main
from robust_planner.errors import BagError
from bagtools import _truncate, write_bag


@pytest.mark.parametrize("setup, match", [
    (lambda p: None, "no such bag"),
    (lambda p: p.mkdir(), r"not a bag folder \(no .mcap file in it\)"),
    (lambda p: (p.mkdir(), (p / "x_0.mcap").write_bytes(b"hello world, not mcap")), "not an MCAP file"),
    (lambda p: (p.mkdir(), _truncate(_full(p.parent), p / "x_0.mcap", 0.5)), "truncated or damaged"),
])
def test_reader_bad_input(tmp_path, setup, match):
    p = tmp_path / "x"
    setup(p)
    with pytest.raises(BagError, match=match):
        BagReader(p)


def _full(parent: Path) -> Path:
    folder = parent / "src_bag"
    if not folder.exists():
        write_bag(folder, 300, chunk_size=2048)
    return folder / "src_bag_0.mcap"


def test_unknown_topic(tmp_path):
    write_bag(tmp_path / "u", 5)
    with pytest.raises(BagError, match="unknown topic '/nope'"):
        list(BagReader(tmp_path / "u").messages(["/nope"]))


# --- a bag is what its metadata.yaml says -------------------------------------------------------------
def _two_recordings(tmp_path, how):
    a, b = tmp_path / "a", tmp_path / "b"
    write_bag(a, 400, max_bytes=20_000)  # split: a_0.mcap, a_1.mcap, ...
    write_bag(b, 300)
    if how == "copied in":
        shutil.copy(b / "b_0.mcap", a / "a_9.mcap")
    elif how == "copied over":
        shutil.copy(b / "b_0.mcap", a / "a_1.mcap")
    elif how == "missing":
        (a / "a_1.mcap").unlink()
    elif how == "metadata garbage":
        (a / "metadata.yaml").write_text("- just\n- a list\n")
    elif how == "metadata fifo":
        (a / "metadata.yaml").unlink()
        os.mkfifo(a / "metadata.yaml")
    return a


@pytest.mark.parametrize("how, match", [
    ("copied in", r"a/a_9.mcap: not one of this bag's files \(metadata.yaml lists a_0.mcap, a_1.mcap"),
    ("copied over", r"a_1.mcap: not this bag's file: it is of recording [0-9a-f]{32}, the bag of recording"),
    ("missing", r"metadata.yaml lists a_1.mcap, which is missing"),
    ("metadata garbage", r"metadata.yaml: not a rosbag2 metadata file"),
    ("metadata fifo", r"metadata.yaml: the bag's metadata.yaml must be a regular file, but this is a FIFO"),
])
@pytest.mark.parametrize("command", [["bag", "info"], ["report"], ["replay"], ["bag", "recover"]])
def test_a_folder_with_files_of_another_recording_is_refused_naming_them(tmp_path, capsys, how, match, command):
    import re

    a = _two_recordings(tmp_path, how)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    argv = command + [str(a)] + (["--out", str(tmp_path / "r")] if command[-1] == "recover" else [])
    if how == "metadata garbage" and command[-1] == "recover":
        assert main(argv) == 0  # recover writes a damaged metadata.yaml anew
        return
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(match, err), err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def test_merge_reads_every_file_of_the_folder(tmp_path):
    a = _two_recordings(tmp_path, "copied in")
    n_a = BagReader(tmp_path / "a", merge=True).message_count
    assert n_a == 440 + 330
    with pytest.raises(BagError, match="another recording's"):
        BagReader(a)


def test_a_bag_of_this_recording_passes_every_check(tmp_path):
    a = _two_recordings(tmp_path, "none")
    r = BagReader(a)
    assert len(r.files) >= 2 and r.message_count == 440


def test_the_split_open_when_the_recorder_was_killed_is_this_bags_file(tmp_path):
    """metadata.yaml is written at each split: the file open at a SIGKILL is not listed yet, but its header
    names this recording, so recover takes it (and a file of another recording is still refused)."""
    a = tmp_path / "a"
    w = write_bag(a, 400, max_bytes=20_000)
    listed = sorted(p.name for p in a.glob("*.mcap"))
    import yaml

    meta = yaml.safe_load((a / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = info["relative_file_paths"][:-1]  # as at the last split before a kill
    info["files"] = info["files"][:-1]
    (a / "metadata.yaml").write_text(yaml.safe_dump(meta))
    assert len(listed) >= 2 and w.recording_id in (a / "metadata.yaml").read_text()
    rep = recover(a, out=tmp_path / "r")
    assert rep.messages == 440 and BagReader(tmp_path / "r").message_count == 440
