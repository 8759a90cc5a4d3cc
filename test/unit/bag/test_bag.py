"""Bags without a ROS graph: message definitions, exact CDR, writer/reader, split, recovery, bad input.

Every bag written here is read back by two independent readers (rosbags'
AnyReader and mcap_ros2) and checked by an MCAP validator (pymcap-cli doctor).
"""
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from robust_planner.bag import cdr, msgdef
from robust_planner.bag.reader import BagReader
from robust_planner.bag.recover import recover
from robust_planner.bag.writer import BagOptions, BagWriter, default_qos
from robust_planner.cli import main
from robust_planner.errors import BagError

from mcap.reader import make_reader

from bagtools import JS, TS, _chunk_offsets, _corrupt, doctor, js_bytes, mcap_ros2_read, rosbags_read, write_bag  # noqa: F401










# --- message definitions and CDR ----------------------------------------------------------------
@pytest.mark.parametrize("typename, deps", [
    ("sensor_msgs/msg/JointState", ["std_msgs/Header", "builtin_interfaces/Time"]),
    ("trajectory_msgs/msg/JointTrajectory", ["std_msgs/Header", "builtin_interfaces/Time",
                                             "trajectory_msgs/JointTrajectoryPoint", "builtin_interfaces/Duration"]),
    ("rosgraph_msgs/msg/Clock", ["builtin_interfaces/Time"]),
    ("diagnostic_msgs/msg/DiagnosticArray", ["diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue",
                                             "std_msgs/Header", "builtin_interfaces/Time"]),
])
def test_full_text_lists_dependencies_like_rosbag2(typename, deps):
    text = msgdef.full_text(typename)
    assert [ln[5:] for ln in text.splitlines() if ln.startswith("MSG: ")] == deps
    assert text.count("=" * 80 + "\nMSG: ") == len(deps)
    assert text.startswith(msgdef.definition(typename))


@pytest.mark.parametrize("name, match", [
    ("no_slash", "must be pkg/msg/Type"),
    ("nonexistent_pkg/msg/Thing", "no message definition for nonexistent_pkg/msg/Thing"),
])
def test_msgdef_errors(name, match):
    with pytest.raises(BagError, match=match):
        msgdef.full_text(name)


@pytest.mark.parametrize("typename, build", [
    (JS, lambda: TS.deserialize_cdr(js_bytes(4, stale=False), JS)),
    ("rosgraph_msgs/msg/Clock", lambda: TS.types["rosgraph_msgs/msg/Clock"](
        clock=TS.types["builtin_interfaces/msg/Time"](sec=3, nanosec=5))),
    ("rcl_interfaces/msg/ParameterEvent", lambda: TS.types["rcl_interfaces/msg/ParameterEvent"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), node="/planner_node",
        new_parameters=[], deleted_parameters=[], changed_parameters=[TS.types["rcl_interfaces/msg/Parameter"](
            name="robust_parameters", value=TS.types["rcl_interfaces/msg/ParameterValue"](
                type=4, bool_value=False, integer_value=0, double_value=0.0, string_value="k",
                byte_array_value=np.array([], np.uint8), bool_array_value=np.array([], bool), integer_array_value=np.array([], np.int64),
                double_array_value=np.array([], float), string_array_value=[]))])),
])
def test_exact_cdr_matches_an_independent_serializer(typename, build):
    """exact() drops stale bytes and zeroes padding: byte for byte rosbags' encoding; decode() agrees."""
    ref = bytes(TS.serialize_cdr(build(), typename))
    padded = bytearray(ref + b"\x55" * 9)
    assert cdr.cdr_size(padded, typename) == len(ref)
    assert cdr.exact(padded, typename) == ref
    assert _same(cdr.decode(ref, typename), TS.deserialize_cdr(ref, typename))


def _same(ours, theirs):
    """Our decoded value (nested dicts and lists) equals rosbags' (dataclasses, numpy arrays), field by field."""
    if hasattr(theirs, "__dataclass_fields__"):
        names = [f for f in theirs.__dataclass_fields__ if f != "__msgtype__"]
        return sorted(ours) == sorted(names) and all(_same(ours[f], getattr(theirs, f)) for f in names)
    if isinstance(theirs, (list, tuple, np.ndarray)):
        return len(ours) == len(theirs) and all(_same(a, b) for a, b in zip(ours, theirs))
    return ours == theirs


def test_decode_values():
    d = cdr.decode(js_bytes(5), JS)
    assert d["name"] == ["motor", "link"] and d["position"] == [5.0, 0.5] and d["effort"] == []
    assert d["header"]["stamp"] == {"sec": 5, "nanosec": 7} and d["header"]["frame_id"] == "ff"


@pytest.mark.parametrize("data, match", [
    (b"\x00\x01\x00\x00\x08\x00", "truncated"),
    (b"\x07\x07\x00\x00" + bytes(40), "bad encapsulation header"),
    (b"\x00", "bad encapsulation header"),
])
def test_cdr_errors(data, match):
    with pytest.raises(BagError, match=match):
        cdr.cdr_size(data, JS)


# --- writer and readers ---------------------------------------------------------------------------


def test_round_trip_through_two_independent_readers(tmp_path):
    folder = tmp_path / "rt"
    write_bag(folder)
    ours = list(BagReader(folder).messages())
    theirs = rosbags_read(folder)
    assert len(ours) == len(theirs) == 220
    for m, (topic, t, msg) in zip(ours, theirs):
        assert (m.topic, m.log_time) == (topic, t)
    js = [x for x in theirs if x[0] == "/joint_states"]
    assert [float(m.position[0]) for _, _, m in js] == [float(i) for i in range(200)]
    other = mcap_ros2_read(folder / "rt_0.mcap", ["/joint_states"])
    assert [d.position[0] for _, _, d in other] == [float(i) for i in range(200)]
    assert other[3][2].header.frame_id == "" and other[5][2].header.frame_id == "ff"
    assert other[0][1].publish_time == other[0][1].log_time - 1000 and other[7][1].sequence == 7
    doctor(folder / "rt_0.mcap")


def test_layout_matches_rosbag2(tmp_path):
    folder = tmp_path / "lay"
    write_bag(folder, 30)
    with open(folder / "lay_0.mcap", "rb") as fh:
        r = make_reader(fh)
        header, summary = r.get_header(), r.get_summary()
        meta = list(r.iter_metadata())
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    for c in summary.channels.values():
        assert "offered_qos_profiles" in c.metadata and "topic_type_hash" in c.metadata
    assert summary.statistics.message_count == 33 and summary.chunk_indexes
    assert [m.name for m in meta] == ["rosbag2"] and "serialized_metadata" in meta[0].metadata
    import yaml

    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["message_count"] == 33
    assert info["relative_file_paths"] == ["lay_0.mcap"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
           for t in info["topics_with_message_count"]}
    assert qos["/clock"]["reliability"] == "best_effort" and qos["/joint_states"]["durability"] == "volatile"


@pytest.mark.parametrize("kw, min_files", [
    (dict(max_bytes=16384, chunk_size=1024), 3),
    (dict(max_duration=0.5, chunk_size=1024), 4),
])
@pytest.mark.slow
def test_split_by_size_or_duration(tmp_path, kw, min_files):
    folder = tmp_path / "split"
    w = write_bag(folder, 200, **kw)
    assert len(w.files) >= min_files
    info = __import__("yaml").safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [p.name for p in w.files]
    assert sum(f["message_count"] for f in info["files"]) == 220
    theirs = rosbags_read(folder)
    assert len(theirs) == 220 and [t for _, t, _ in theirs] == sorted(t for _, t, _ in theirs)
    for p in w.files:
        doctor(p)


@pytest.mark.parametrize("max_bytes, chunk", [(60_000, 256 * 1024), (60_000, 16 * 1024), (20_000, 4096)])
def test_split_files_stay_within_max_bag_size_plus_one_chunk(tmp_path, max_bytes, chunk):
    folder = tmp_path / "sized"
    w = write_bag(folder, 1500, max_bytes=max_bytes, chunk_size=chunk)
    sizes = [p.stat().st_size for p in w.files]
    assert len(sizes) >= 2
    assert max(sizes) <= max_bytes + chunk, sizes  # the documented bound, as rosbag2's
    assert len(list(BagReader(folder).messages())) == 1650


def test_refuses_to_overwrite(tmp_path):
    folder = tmp_path / "keep"
    write_bag(folder, 5)
    with pytest.raises(BagError, match="already exists; refusing to overwrite"):
        BagWriter(folder)
    assert BagReader(folder).message_count == 6  # untouched
    write_bag(folder, 3, overwrite=True)
    assert BagReader(folder).message_count == 4


def _truncate(src: Path, dst: Path, fraction: float) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])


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






@pytest.fixture
def corrupt_bag(tmp_path):
    folder = tmp_path / "bad"
    write_bag(folder, 2000, chunk_size=4096)
    return folder


@pytest.mark.parametrize("how", ["zeros", "bitflip"])
def test_a_corrupt_chunk_is_found_and_named(corrupt_bag, how):
    at = _corrupt(corrupt_bag, 3, how)
    bad = BagReader(corrupt_bag).verify()
    assert [(c.index, c.offset) for c in bad] == [(3, at)] and bad[0].messages > 0
    with pytest.raises(BagError, match=rf"chunk 3 at byte {at} is corrupt .*bag recover"):
        list(BagReader(corrupt_bag).messages())
    with pytest.raises(BagError, match=rf"chunk 3 at byte {at} is corrupt"):
        BagReader(corrupt_bag).check()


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


@pytest.mark.parametrize("final_flush, at_least", [(False, 40), (True, 50)])
def test_flush_by_time_makes_a_killed_recording_lose_at_most_the_flush_period(tmp_path, final_flush, at_least):
    """Chunks older than flush_period are written though far from full: a copy of the unfinished file (what a
    SIGKILL leaves) recovers everything but the last second (oracle: recovery of the copy)."""
    import shutil

    from robust_planner.bag.recover import recover

    now = [0.0]
    w = BagWriter(tmp_path / "slow", BagOptions(chunk_size=1 << 20, flush_period=1.0), clock=lambda: now[0])
    w.add_topic("/joint_states", JS, [default_qos()])
    for i in range(50):  # 4.9 s at 10 Hz: one 1 MiB chunk would hold all of them
        now[0] = i * 0.1
        t = 1_700_000_000_000_000_000 + i * 100_000_000
        w.write("/joint_states", cdr.exact(js_bytes(i), JS), t, t, i)
    if final_flush:
        now[0] = 6.0
        w.flush_due()  # the recorder's timer, once the open chunk is a second old
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(w.files[0], killed / "killed_0.mcap")
    w.close()
    rep = recover(killed)
    assert at_least <= rep.messages <= 50
    assert len(list(BagReader(rep.output).messages())) == rep.messages


@pytest.mark.parametrize("budget", [3_000, 60_000, 200_000])
@pytest.mark.slow
def test_a_failed_write_finishes_the_bag_up_to_its_last_complete_chunk(tmp_path, monkeypatch, budget):
    """A disk that fills after ``budget`` bytes (ENOSPC from the file): BagError saying so, and a finished bag
    that two independent readers and the validator accept, holding a prefix of what was written."""
    import errno

    from robust_planner.bag import writer as W

    left = [budget]
    real = W._Flushing.write

    def write(self, data):
        left[0] -= len(data)
        if left[0] < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, data)

    monkeypatch.setattr(W._Flushing, "write", write)
    w = BagWriter(tmp_path / "full", BagOptions(chunk_size=4096))
    w.add_topic("/joint_states", JS, [default_qos()])
    with pytest.raises(BagError, match=r"write failed \(No space left on device\); stopped, the bag is finished"):
        for i in range(100_000):
            t = 1_700_000_000_000_000_000 + i * 10_000_000
            w.write("/joint_states", cdr.exact(js_bytes(i), JS), t, t, i)
    with pytest.raises(BagError, match="the bag is closed"):
        w.write("/joint_states", cdr.exact(js_bytes(0), JS), 1, 1, 0)
    w.close()  # idempotent after the failure
    monkeypatch.setattr(W._Flushing, "write", real)
    folder = tmp_path / "full"
    assert sorted(p.name for p in folder.iterdir()) == ["full_0.mcap", "metadata.yaml"]  # no reserve left
    r = BagReader(folder)
    assert r.verify() == [] and r.message_count == w.message_count
    theirs = rosbags_read(folder)
    js = [int(m.position[0]) for _, _, m in theirs]
    assert js == list(range(len(js))) and len(js) == r.message_count
    if budget > 3_000:
        assert len(js) > 0
    doctor(folder / "full_0.mcap")


def test_a_bag_that_cannot_keep_its_reserve_is_refused_and_leaves_nothing(tmp_path, monkeypatch):
    import errno

    def no_space(fd, offset, size):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "posix_fallocate", no_space)
    with pytest.raises(BagError, match=r"cannot keep 262144 bytes free for finishing the bag: No space left"):
        BagWriter(tmp_path / "nospace")
    assert not (tmp_path / "nospace").exists()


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


def test_the_field_comparison_sees_a_changed_or_missing_field():
    msg = TS.types["rosgraph_msgs/msg/Clock"](clock=TS.types["builtin_interfaces/msg/Time"](sec=3, nanosec=5))
    assert _same({"clock": {"sec": 3, "nanosec": 5}}, msg)
    assert not _same({"clock": {"sec": 4, "nanosec": 5}}, msg)
    assert not _same({"clock": {"sec": 3}}, msg)
