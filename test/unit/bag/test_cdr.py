"""Exact CDR: byte for byte rosbags' encoding, decoded alike, and the refusals of a short payload."""
import numpy as np
import pytest
from robust_planner.bag import cdr
from robust_planner.errors import BagError
from bagtools import JS, TS, js_bytes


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


def test_the_field_comparison_sees_a_changed_or_missing_field():
    msg = TS.types["rosgraph_msgs/msg/Clock"](clock=TS.types["builtin_interfaces/msg/Time"](sec=3, nanosec=5))
    assert _same({"clock": {"sec": 3, "nanosec": 5}}, msg)
    assert not _same({"clock": {"sec": 4, "nanosec": 5}}, msg)
    assert not _same({"clock": {"sec": 3}}, msg)
