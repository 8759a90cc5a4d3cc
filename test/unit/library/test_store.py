"""The library folder (robust_planner.library.store) and a node's lookup in it (robust_planner.library.lookup):
all-or-nothing entries, an index consistent with the files, and the tolerances of a match."""
import json

import numpy as np
import pytest

from robust_planner.errors import ConfigError
from robust_planner.library.entry import entry_key, plan_entry, task_of
from robust_planner.library.lookup import Library
from robust_planner.library.run import index_row
from robust_planner.library.spec import load_spec
from robust_planner.library.store import LibraryStore

SPEC = """\
config: mass_spring.yaml
stations: {far: 1.0, near: 0.5, zero: 0.0}
moves: [[far, zero], [near, zero]]
variants: {soft: {k: 1.0}, stiff: {k: 1.2}}
request: {duration: 2.0, robust: "", effort_limit: 0}
"""


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """A library of the spec's four entries, planned here in-process, and its folder."""
    d = tmp_path_factory.mktemp("lib")
    (d / "spec.yaml").write_text(SPEC)
    spec = load_spec(d / "spec.yaml")
    store = LibraryStore(d / "out")
    done = {}
    for e in spec.entries:
        k = entry_key(e.config)
        done[k] = store.commit(plan_entry(task_of(e.config, k, e.name)), {"id": "t", "where": "test"})
    store.write_index([index_row(e, done[entry_key(e.config)]) for e in spec.entries], "spec.yaml", 0)
    return spec, store


def test_the_index_lists_every_entry_with_its_files(library):
    spec, store = library
    index = json.loads((store.root / "index.json").read_text())
    assert index["counts"] == {"planned": 4, "failed": 0, "pending": 0}
    assert [r["name"] for r in index["entries"]] == [e.name for e in spec.entries]
    for r in index["entries"]:
        assert (store.root / r["plan"]).is_file() and (store.root / r["csv"]).is_file()
        assert r["tf"] == 2.0 and r["success"] and "run" not in r
    assert "| far>zero/soft | planned | 2.0000 |" in (store.root / "summary.md").read_text()


def test_a_damaged_result_file_counts_as_not_done(library, tmp_path):
    spec, store = library
    copy = LibraryStore(tmp_path / "copy")
    import shutil

    shutil.copytree(store.root, copy.root)
    keys = sorted(copy.results())
    assert len(keys) == 4
    (copy.entries / f"{keys[0]}.json").write_text('{"format": "robust_planner.library/1", "key": ')  # cut short
    (copy.entries / f"{keys[1]}.csv").unlink()  # its result names a file that is gone
    assert sorted(copy.results()) == keys[2:]


@pytest.mark.parametrize("change, start, hit", [
    ({}, None, "far>zero/soft"),
    ({"start_positions": [1.0 + 5e-4]}, None, "far>zero/soft"),  # within the tolerance
    ({"start_positions": [1.0 + 5e-3]}, None, None),  # beyond it: planned online
    ({}, [1.0, 5e-3], None),  # the plant still moves: planned online
    ({"start_positions": [0.5], "model_parameters": {"m": 1.0, "k": 1.2}}, None, "near>zero/stiff"),
    ({"model_parameters": {"m": 1.0, "k": 1.1}}, None, None),  # no such variant
    ({"duration": 2.5}, None, None),
    ({"start_from": "measured", "start_delay": 1.0}, [1.0, 0.0], "far>zero/soft"),  # how the node runs it: the same
])
def test_a_request_is_answered_from_the_entry_it_matches(library, change, start, hit):
    spec, store = library
    lib = Library.load(store.root)
    assert lib.count == 4
    cfg = spec.entries[0].config.with_(**change) if change else spec.entries[0].config
    found = lib.match(cfg, start, 1e-3)
    assert (found.name if found else None) == hit
    if found:
        np.testing.assert_array_equal(found.profile.goal, [0.0, 0.0])


@pytest.mark.parametrize("write, match", [
    (None, "index.json"),
    ("[]", "not a robust_planner library index"),
    ("{", "not JSON"),
])
def test_a_folder_that_is_no_library_is_refused_in_one_line(tmp_path, write, match):
    if write is not None:
        (tmp_path / "index.json").write_text(write)
    with pytest.raises(ConfigError, match=match):
        Library.load(tmp_path)
