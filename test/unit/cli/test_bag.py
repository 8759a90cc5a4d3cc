"""`robust-planner bag info|recover`: one line per failure, what was lost said."""
import shutil
import pytest
from robust_planner.cli import main
from bagtools import _corrupt, write_bag


@pytest.mark.parametrize("argv, match", [
    (["bag", "info", "{bag}"], r"chunk 3 at byte \d+ is corrupt"),
    (["report", "{bag}"], r"chunk 3 at byte \d+ is corrupt"),
    (["bag", "recover", "{bag}", "--out", "{bag}"], "already exists"),
    (["bag", "recover", "{bag}", "--out", "{tmp}/x", "--in-place"], "not both"),
    (["bag", "recover", "{bag}", "--out", "{tmp}/missing/x"], "does not exist"),
    (["bag", "info", "{bag}", "--in-place"], "options of `bag recover`"),
])
def test_corrupt_bag_cli_is_one_line(corrupt_bag, tmp_path, capsys, argv, match):
    _corrupt(corrupt_bag, 3, "zeros")
    listing = sorted(str(p) for p in tmp_path.rglob("*"))
    args = [a.format(bag=corrupt_bag, tmp=tmp_path) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(match, err), err
    assert sorted(str(p) for p in tmp_path.rglob("*")) == listing  # nothing written


def test_recover_cli_says_what_was_lost(corrupt_bag, tmp_path, capsys):
    _corrupt(corrupt_bag, 3, "zeros")
    assert main(["bag", "recover", str(corrupt_bag), "--out", str(tmp_path / "fixed")]) == 0
    out = capsys.readouterr().out
    assert "dropped " in out and "1 corrupt chunk(s) dropped" in out and "messages lost" in out
    assert main(["bag", "info", str(tmp_path / "fixed")]) == 0
    assert "every chunk passed its CRC check" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["bag", "info", "{tmp}/missing"], "no such bag"),
    (["bag", "recover", "{tmp}"], "not a bag folder"),
    (["report", "{tmp}/missing"], "no such bag"),
    (["report", "{bag}"], "no joint_trajectory topic"),
    (["report", "{bag}", "--settle", "-1"], "--settle must be in \\(0, 10000\\] s"),
])
def test_bag_cli_errors_are_one_line(tmp_path, capsys, argv, match):
    bag = tmp_path / "b"
    write_bag(bag, 3)
    (tmp_path / "empty").mkdir()
    args = [a.format(tmp=tmp_path / "empty", bag=bag) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("robust-planner: error:") and __import__("re").search(match, err)


def test_bag_info_cli(tmp_path, capsys):
    write_bag(tmp_path / "i", 10)
    assert main(["bag", "info", str(tmp_path / "i")]) == 0
    out = capsys.readouterr().out
    assert "11 messages" in out and "/joint_states" in out and "reliable/volatile" in out
    shutil.rmtree(tmp_path / "i")
