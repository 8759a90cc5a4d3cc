"""The all-or-nothing writer: every output is written, or none is, and a bad path is refused first."""
import os

import pytest

from robust_planner.errors import PlanFileError
from robust_planner.util.outputs import Outputs, clean_json, json_text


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


@pytest.mark.parametrize("data", [
    {"t": [0.0, 0.5, 1.0], "states": [[0.0, 1.0], [2.0, float("nan")]], "ok": True, "name": "x", "none": None},
    {"limit_use": [{"limit": "u effort", "peak": 2.5}], "empty": [], "nothing": {}, "mixed": [1, "a", [2]]},
    {"nested": {"deep": {"row": [1, 2, float("inf")]}}, "keys": {1: "one"}, "tuple": (1.0, 2.0)},
    [[1.0, 2.0], {"a": -float("inf")}],
    3.5,
])
def test_json_text_is_the_indented_dump_with_rows_of_numbers_on_one_line(data):
    import json

    text = json_text(data)
    assert json.loads(text) == json.loads(json.dumps(clean_json(data), indent=1, allow_nan=False))


def test_json_text_puts_a_plans_arrays_on_their_own_lines():
    text = json_text({"t": [0.0, 0.001], "states": [[0.0, 1.0], [2.0, 3.0]], "success": True})
    assert text.splitlines() == ["{", ' "t": [0.0, 0.001],', ' "states": [[0.0, 1.0], [2.0, 3.0]],',
                                 ' "success": true', "}"]
