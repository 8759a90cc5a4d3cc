"""Sealing: a file cut after its last whole record gets a summary again, and an independent reader (mcap's,
CRCs checked) reads every message of the chunks kept."""
import shutil

import pytest
from mcap.reader import make_reader

from bagtools import _chunk_offsets, write_bag
from robust_planner.bag.seal import seal
from robust_planner.errors import BagError


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        return sum(1 for _ in reader.iter_messages()), reader.get_summary()


@pytest.mark.parametrize("keep", [1, 3, 7])
def test_a_cut_file_is_sealed_after_its_last_whole_chunk(tmp_path, keep):
    write_bag(tmp_path / "b", 2000, chunk_size=4096)
    src = tmp_path / "b" / "b_0.mcap"
    whole, _ = _messages(src)
    offsets = _chunk_offsets(src)
    cut = tmp_path / "cut.mcap"
    shutil.copy(src, cut)
    counts = seal(cut, offsets[keep])  # the first `keep` chunks and their message indexes are whole
    n, summary = _messages(cut)
    assert n == sum(counts.values()) and 0 < n < whole
    assert summary is not None and len(summary.chunk_indexes) == keep
    assert sum(summary.statistics.channel_message_counts.values()) == n


def test_sealing_a_file_that_cannot_be_opened_is_one_error(tmp_path):
    with pytest.raises(BagError, match="cannot finish the file"):
        seal(tmp_path / "missing.mcap", 100)
