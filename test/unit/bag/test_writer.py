"""The bag writer: readable by two independent readers, rosbag2's layout, splits, flushes, a failed write finished in place."""
import os
import shutil
import pytest
from robust_planner.bag import cdr
from robust_planner.bag.reader import BagReader
from robust_planner.bag.recover import recover
from robust_planner.bag.writer import BagOptions, BagWriter, default_qos
from robust_planner.errors import BagError
from mcap.reader import make_reader
from bagtools import JS, doctor, js_bytes, mcap_ros2_read, rosbags_read, write_bag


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


@pytest.mark.parametrize("final_flush, at_least", [(False, 40), (True, 50)])
def test_flush_by_time_makes_a_killed_recording_lose_at_most_the_flush_period(tmp_path, final_flush, at_least):
    """Chunks older than flush_period are written though far from full: a copy of the unfinished file (what a
    SIGKILL leaves) recovers everything but the last second (oracle: recovery of the copy)."""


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
