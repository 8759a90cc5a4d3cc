"""The all-or-nothing writer: every output is written, or none is, and a bad path is refused first."""
import os

import pytest

from robust_planner.errors import PlanFileError
from robust_planner.util.outputs import Outputs, clean_json


def test_outputs_appear_together_at_commit(tmp_path):
    out = Outputs(tmp_path / "new")
    out.text(tmp_path / "new" / "a.txt", "A")
    out.json(tmp_path / "new" / "b.json", {"x": float("nan"), "y": [1.0]})
    assert not (tmp_path / "new").exists()
    out.commit()
    assert (tmp_path / "new" / "a.txt").read_text() == "A"
    assert (tmp_path / "new" / "b.json").read_text().replace(" ", "").replace("\n", "") == '{"x":null,"y":[1.0]}'


def test_a_failing_writer_leaves_nothing_behind(tmp_path):
    out = Outputs(tmp_path / "new")
    out.text(tmp_path / "new" / "a.txt", "A")

    def broken(_tmp):
        raise OSError(28, "No space left on device")

    out.add(tmp_path / "new" / "b.bin", broken)
    with pytest.raises((PlanFileError, OSError)):
        out.commit()
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("target, match", [
    (lambda d: d / "nofolder" / "x.json", "folder .*nofolder does not exist"),
    (lambda d: d, "is a folder, not a file"),
    (lambda d: os.mkfifo(d / "p") or d / "p", "exists and is a FIFO"),
    (lambda d: "", "an output path is empty"),
])
def test_a_path_that_cannot_be_written_is_refused_before_the_work(tmp_path, target, match):
    with pytest.raises(PlanFileError, match=match):
        Outputs.precheck(target(tmp_path))


def test_one_path_for_two_outputs_is_refused(tmp_path):
    with pytest.raises(PlanFileError, match="given for two outputs"):
        Outputs.precheck(tmp_path / "a.json", tmp_path / "a.json")


def test_clean_json_turns_what_json_cannot_hold_into_null():
    assert clean_json({"a": float("inf"), "b": (1, float("nan"))}) == {"a": None, "b": [1, None]}
