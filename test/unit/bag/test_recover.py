"""bag recover keeps every message an intact structure proves: damaged headers, footers, summaries, broken
records, zero-filled tails; it never replaces a file with a poorer copy unless told to; it leaves nothing
behind when interrupted. Counts are checked with rosbags, a reader that shares no code with ours."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from bagtools import _chunk_offsets, doctor, rosbags_read, write_bag
from robust_planner.bag.integrity import walked
from robust_planner.bag.reader import BagReader
from robust_planner.bag.recover import recover
from robust_planner.errors import BagError

N = 2200  # write_bag(n): n /joint_states and n / 10 /clock messages


def _damage(folder: Path, how: str) -> None:
    f = next(folder.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    if how == "header length":  # byte 10: inside the header record's length field
        data[10] ^= 0xFF
    elif how == "magic":
        data[2] ^= 0xFF
    elif how == "footer":  # the footer's summary start: the summary cannot be found through it
        data[-25] ^= 0xFF
    elif how == "summary":  # the summary section (chunk indexes, statistics) overwritten
        summary_start = int.from_bytes(data[-28:-20], "little")  # the footer: ..., summary_start, offset, crc, magic
        assert 0 < summary_start < len(data) - 37
        data[summary_start:summary_start + 64] = bytes(64)
    elif how == "record between chunks":  # a message index after the second chunk broken
        at = _chunk_offsets(f)[1]
        length = int.from_bytes(data[at + 1:at + 9], "little")
        data[at + 9 + length:at + 9 + length + 9] = b"\xff" * 9
    elif how == "killed, zero tail":  # a writer killed mid-file, with space reserved and never written
        data = data[: len(data) * 2 // 3] + bytes(3 * 2**20)
    f.write_bytes(bytes(data))


@pytest.mark.parametrize("how, lost_at_most", [
    ("header length", 0),
    ("magic", 0),
    ("footer", 0),
    ("summary", 0),
    ("record between chunks", 0),
    ("killed, zero tail", N),  # the tail after the cut is gone; everything before it is kept
])
@pytest.mark.slow
def test_recover_keeps_every_readable_message(tmp_path, how, lost_at_most):
    bag = tmp_path / "bag"
    write_bag(bag, 2000)
    total = len(rosbags_read(bag))
    _damage(bag, how)
    readable = sum(1 for _ in walked_messages(bag))
    rep = recover(bag, out=tmp_path / "r")
    theirs = rosbags_read(tmp_path / "r")
    assert rep.messages == len(theirs) >= readable  # never fewer than the readable chunks hold
    assert total - len(theirs) <= lost_at_most
    if lost_at_most == 0:
        assert len(theirs) == total and rep.lost == 0
    assert BagReader(tmp_path / "r").verify() == []
    doctor(next((tmp_path / "r").glob("*.mcap")))
    # bag info reports exactly the faults recover acted on (one verdict)
    assert [line for f in BagReader_files(bag) for line in walked(f).faults()] == rep.faults != []


def walked_messages(bag):
    from robust_planner.bag.integrity import walk
    from mcap.records import Message

    for f in BagReader_files(bag):
        yield from (r for r in walk(f) if isinstance(r, Message))


def BagReader_files(bag):
    from robust_planner.bag.reader import bag_files

    return bag_files(bag)


def test_in_place_repairs_a_damaged_header_without_loss(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, 2000)
    total = len(rosbags_read(bag))
    _damage(bag, "header length")
    rep = recover(bag, in_place=True)
    assert rep.messages == total and len(rosbags_read(bag)) == total
    assert (bag / "bag_0.mcap.damaged").exists() and rep.repaired


def test_a_zero_filled_tail_is_crossed_at_disk_speed(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, 2000)
    f = next(bag.glob("*.mcap"))
    with open(f, "r+b") as fh:  # cut where a killed writer stopped, then 64 MiB of reserved zeros
        fh.truncate(f.stat().st_size * 2 // 3)
        fh.seek(0, 2)
        fh.write(bytes(64 * 2**20))
    rep = recover(bag, out=tmp_path / "r")
    assert rep.messages > 1000 and rep.cut == [str(f)]
    assert any("zero-filled" in line and "the tail a crashed writer left" in line for line in rep.faults)


def test_garbage_with_no_chunk_is_still_refused(tmp_path):
    bag = tmp_path / "g"
    bag.mkdir()
    (bag / "g_0.mcap").write_bytes(b"\x06" * 100 + b"not an MCAP file" * 10)
    with pytest.raises(BagError, match="not an MCAP file .*nothing was written"):
        recover(bag, out=tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_a_stale_temporary_of_a_killed_recover_is_swept(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, 200)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".r.recovering-{dead.pid}-abc"
    stale.mkdir()
    (stale / "bag_0.mcap").write_bytes(b"half")
    mine = tmp_path / f".other.recovering-{os.getpid()}-xyz"  # a live recover's: left alone
    mine.mkdir()
    recover(bag, out=tmp_path / "r")
    assert not stale.exists() and mine.exists()


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.slow
def test_an_interrupted_recover_leaves_nothing_behind(tmp_path, sig, code):
    bag = tmp_path / "big"
    write_bag(bag, 60000, chunk_size=4096)  # many chunks: long enough to be interrupted
    proc = subprocess.Popen([sys.executable, "-m", "robust_planner.cli", "bag", "recover", str(bag), "--out",
                             str(tmp_path / "r")], stderr=subprocess.PIPE, text=True)
    from conftest import wait_for

    assert wait_for(lambda: list(tmp_path.glob(".r.recovering-*")) or proc.poll() is not None, 60)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("recover finished before the signal arrived")
    assert proc.returncode == code, err
    assert list(tmp_path.glob(".r.recovering-*")) == [] and not (tmp_path / "r").exists()
    assert err.strip().count("\n") == 0 and "Traceback" not in err, err
