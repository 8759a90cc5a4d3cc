"""The client's parameter messages (rcl_interfaces/Parameter from Python values), without DDS."""
import pytest
from rcl_interfaces.msg import ParameterType

from robust_planner.ros.client import parameter_msg


@pytest.mark.parametrize("value, kind, field, want", [
    (True, ParameterType.PARAMETER_BOOL, "bool_value", True),
    (4, ParameterType.PARAMETER_INTEGER, "integer_value", 4),
    (2.5, ParameterType.PARAMETER_DOUBLE, "double_value", 2.5),
    ("k", ParameterType.PARAMETER_STRING, "string_value", "k"),
    ([0.1, 1], ParameterType.PARAMETER_DOUBLE_ARRAY, "double_array_value", [0.1, 1.0]),
    (["motor", "link"], ParameterType.PARAMETER_STRING_ARRAY, "string_array_value", ["motor", "link"]),
])
def test_a_value_becomes_the_parameter_of_its_type(value, kind, field, want):
    msg = parameter_msg("p", value)
    got = getattr(msg.value, field)
    assert msg.name == "p" and msg.value.type == kind
    assert (list(got) if isinstance(want, list) else got) == want


@pytest.mark.parametrize("value", [None, {"a": 1}, [1, "x"], [True, 2]])
def test_a_value_of_no_parameter_type_is_refused(value):
    with pytest.raises(ValueError, match="unsupported parameter value for p"):
        parameter_msg("p", value)
