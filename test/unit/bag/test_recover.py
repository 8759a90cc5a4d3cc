"""bag recover keeps every message an intact structure proves: damaged headers, footers, summaries, broken
records, zero-filled tails; it never replaces a file with a poorer copy unless told to; it leaves nothing
behind when interrupted. Counts are checked with rosbags, a reader that shares no code with ours."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from bagtools import _chunk_offsets, _corrupt, _truncate, doctor, rosbags_read, write_bag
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


# --- moved from the writer's tests: recovering bags cut or corrupted after writing -------------------


@pytest.mark.slow
def test_recover_keeps_every_complete_chunk(tmp_path):
    full = tmp_path / "full"
    write_bag(full, 2000, chunk_size=4096)
    cut = tmp_path / "cut"
    cut.mkdir()
    _truncate(full / "full_0.mcap", cut / "cut_0.mcap", 0.6)
    with pytest.raises(BagError, match="bag recover"):
        BagReader(cut)
    # independent count: messages inside the chunks that are whole in the cut file
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    whole = 0
    try:
        with open(cut / "cut_0.mcap", "rb") as fh:
            for rec in StreamReader(fh, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    inner = (zstandard.ZstdDecompressor().decompress(rec.data, max_output_size=rec.uncompressed_size)
                             if rec.compression == "zstd" else rec.data)
                    pos = 0  # chunk content: records of opcode (1 byte), length (uint64 LE), body
                    while pos < len(inner):
                        whole += inner[pos] == 0x05  # Message
                        pos += 9 + int.from_bytes(inner[pos + 1:pos + 9], "little")
    except Exception:  # noqa: BLE001 - the cut chunk ends the scan
        pass
    before = (cut / "cut_0.mcap").read_bytes()
    rep = recover(cut)
    assert not rep.complete and rep.messages == whole > 0 and rep.cut and not rep.corrupt
    assert (cut / "cut_0.mcap").read_bytes() == before  # the input is never rewritten unless asked
    out = tmp_path / "cut_recovered"
    assert rep.output == str(out) and sorted(p.name for p in out.iterdir()) == ["cut_0.mcap", "metadata.yaml"]
    doctor(out / "cut_0.mcap")
    theirs = rosbags_read(out)
    assert len(theirs) == whole
    js = [float(m.position[0]) for topic, _, m in theirs if topic == "/joint_states"]
    assert js == [float(i) for i in range(len(js))]  # a prefix: nothing skipped


def test_recover_a_complete_bag_changes_nothing(tmp_path):
    folder = tmp_path / "ok"
    write_bag(folder, 50)
    rep = recover(folder, out=tmp_path / "copy")
    assert rep.complete and rep.messages == 55 and rep.lost == 0
    assert len(rosbags_read(tmp_path / "copy")) == 55
    rep = recover(folder, in_place=True)
    assert rep.complete and rep.files == [] and not list(folder.glob("*.damaged"))  # nothing to repair


@pytest.mark.parametrize("how", ["zeros", "bitflip"])
@pytest.mark.slow
def test_recover_drops_corrupt_chunks_and_counts_the_loss(corrupt_bag, tmp_path, how):
    import hashlib

    _corrupt(corrupt_bag, 3, how)
    _corrupt(corrupt_bag, 10, how)
    digest = hashlib.sha256((corrupt_bag / "bad_0.mcap").read_bytes()).hexdigest()
    rep = recover(corrupt_bag)
    assert [c.index for c in rep.corrupt] == [3, 10] and not rep.cut and not rep.complete
    assert hashlib.sha256((corrupt_bag / "bad_0.mcap").read_bytes()).hexdigest() == digest  # input untouched
    out = Path(rep.output)
    theirs = rosbags_read(out)  # an independent reader accepts the result
    assert len(theirs) == rep.messages == 2200 - rep.lost and rep.lost > 0
    js = [int(m.position[0]) for topic, _, m in theirs if topic == "/joint_states"]
    assert js == sorted(js) and len(set(range(2000)) - set(js)) > 0  # a gap where the chunks were
    doctor(out / "bad_0.mcap")
    assert BagReader(out).verify() == []
    with pytest.raises(BagError, match="already exists"):
        recover(corrupt_bag)  # the output of the first run is not overwritten


def test_recover_in_place_keeps_the_damaged_original(corrupt_bag):
    _corrupt(corrupt_bag, 2, "zeros")
    original = (corrupt_bag / "bad_0.mcap").read_bytes()
    before = sorted(p.name for p in corrupt_bag.iterdir())
    # a copy with fewer messages (a corrupt chunk) never replaces the file unless the loss is allowed
    with pytest.raises(BagError, match=r"bad_0.mcap: its recovered copy would hold 2165 of its 2200 messages; "
                                       r"--in-place keeps the original unless --allow-loss"):
        recover(corrupt_bag, in_place=True)
    assert sorted(p.name for p in corrupt_bag.iterdir()) == before
    assert (corrupt_bag / "bad_0.mcap").read_bytes() == original
    rep = recover(corrupt_bag, in_place=True, allow_loss=True)
    assert rep.output == str(corrupt_bag) and len(rep.corrupt) == 1
    assert (corrupt_bag / "bad_0.mcap.damaged").read_bytes() == original
    assert len(rosbags_read(corrupt_bag)) == rep.messages


def test_recover_writes_nothing_when_a_later_file_is_garbage(tmp_path):
    folder = tmp_path / "two"
    write_bag(folder, 300, chunk_size=2048)
    (folder / "two_1.mcap").write_bytes(b"garbage, not an MCAP file at all")
    (folder / "metadata.yaml").unlink()  # as a killed recorder leaves its folder: no file list to go by
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    for kw in ({}, {"in_place": True}):
        with pytest.raises(BagError, match=r"two_1.mcap: not an MCAP file .*nothing was written"):
            recover(folder, **kw)
        assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["two"]
