"""The record walk: a corrupt chunk is found and named."""
import pytest
from robust_planner.bag.reader import BagReader
from robust_planner.errors import BagError
from bagtools import _corrupt


@pytest.mark.parametrize("how", ["zeros", "bitflip"])
def test_a_corrupt_chunk_is_found_and_named(corrupt_bag, how):
    at = _corrupt(corrupt_bag, 3, how)
    bad = BagReader(corrupt_bag).verify()
    assert [(c.index, c.offset) for c in bad] == [(3, at)] and bad[0].messages > 0
    with pytest.raises(BagError, match=rf"chunk 3 at byte {at} is corrupt .*bag recover"):
        list(BagReader(corrupt_bag).messages())
    with pytest.raises(BagError, match=rf"chunk 3 at byte {at} is corrupt"):
        BagReader(corrupt_bag).check()
