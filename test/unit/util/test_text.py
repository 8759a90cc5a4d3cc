"""Bounded text for error messages: a huge or deeply nested value is never printed whole."""
from robust_planner.util.text import MAX_MESSAGE, short


def test_a_huge_list_is_cut():
    text = short(list(range(10**6)))
    assert len(text) < 80 and text.startswith("[0, 1, 2") and "..." in text


def test_a_deep_nest_and_a_long_string_are_cut():
    deep = [[[[[["x"]]]]]]
    assert "..." in short(deep)
    assert len(short("y" * 10_000)) < 80


def test_a_short_value_is_its_repr():
    assert short({"k": 1.5}) == "{'k': 1.5}" and MAX_MESSAGE >= 200
