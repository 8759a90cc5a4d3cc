"""SPEC.yaml (robust_planner.library.spec): the entries it makes, and every fault refused before any work
with one line naming the file and the item."""
import textwrap

import pytest

from robust_planner.errors import ConfigError
from robust_planner.library.spec import load_spec

BASE = """\
config: flexible_joint.yaml
stations: {home: 0.0, a: 0.1, b: [0.2, 0.2]}
moves: all
variants: {light: {J2: 0.8}, heavy: {J2: 1.2}}
request: {duration: auto, robust: k, effort_limit: 2.5}
"""


def _spec(tmp_path, text):
    p = tmp_path / "spec.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_the_entries_are_the_product_of_moves_and_variants(tmp_path):
    spec = load_spec(_spec(tmp_path, BASE))
    assert len(spec.entries) == 6 * 2
    e = spec.entries[0]
    assert e.name == "home>a/light" and (e.start, e.goal, e.variant, e.limits) == ("home", "a", "light", "")
    cfg = e.config
    assert cfg.start_positions == (0.0,) * 2 or list(cfg.start_positions) in ([0.0, 0.0], [0.0])
    assert list(cfg.goal_state[:2]) == [0.1, 0.1] and cfg.parameters["J2"] == 0.8
    assert cfg.duration is None and cfg.robust_terms == ("k",) and cfg.effort_limit == 2.5
    assert cfg.start_from == "parameter"
    assert spec.entries[-1].name == "b>a/heavy"


def test_a_move_list_and_limit_variants(tmp_path):
    text = BASE.replace("moves: all", "moves: [[home, b], [b, home]]") + (
        "limits: {slow: {motor: {has_velocity_limits: true, max_velocity: 0.5}}, free: {}}\n")
    spec = load_spec(_spec(tmp_path, text))
    assert [e.name for e in spec.entries][:2] == ["home>b/light/slow", "home>b/light/free"]
    assert spec.entries[0].config.joint_limits and not spec.entries[1].config.joint_limits


@pytest.mark.parametrize("change, match", [
    (("moves: all", "moves: [[home, nowhere]]"), "unknown station 'nowhere'"),
    (("moves: all", "moves: [[home, home]]"), "home>home goes nowhere"),
    (("moves: all", "moves: [[home, a], [home, a]]"), "home>a is given twice"),
    (("b: [0.2, 0.2]", "b: {motor: 0.2, elbow: 0.2}"), "station b: unknown joint 'elbow'"),
    (("b: [0.2, 0.2]", "b: {motor: 0.2}"), "station b: joint 'link' not given"),
    (("b: [0.2, 0.2]", "b: [0.2, 0.2, 0.2]"), "station b: expected one number or 2"),
    (("{J2: 0.8}", "{mass: 0.8}"), "variants: light: unknown parameter 'mass'"),
    (("{J2: 0.8}", "{J2: heavy}"), "variants: light: J2 must be a number"),
    (("variants: {light: {J2: 0.8}, heavy: {J2: 1.2}}", "variants: {}"), "an empty grid"),
    (("stations: {home: 0.0, a: 0.1, b: [0.2, 0.2]}", "stations: {home: 0.0}"), "at least two stations"),
    (("stations: {home: 0.0, a: 0.1,", "stations: {home: 0.0, home: 0.1,"), "duplicate name 'home' at line 2"),
    (("request: {", "request: {speed: 1, "), "request: unknown key"),
    (("config: flexible_joint.yaml", "config: no_such.yaml"), "no such config file"),
    (("moves: all", "moves: all\nextra: 1"), "unknown key\\(s\\) extra"),
    (("b: [0.2, 0.2]", "b: [0.2, 0.0]"), "entry home>b/light: .*goal_positions .* is not a rest state"),
    (("effort_limit: 2.5", "effort_limit: 0"), "auto"),
    (("effort_limit: 2.5", "effort_limit: " + "9" * 5000), "malformed YAML: .*digits"),  # Python refuses the int
    (("moves: all", "moves: [all"), "malformed YAML at line"),
])
def test_a_fault_is_one_line_naming_the_file(tmp_path, change, match):
    path = _spec(tmp_path, BASE.replace(*change))
    with pytest.raises(ConfigError, match=match) as info:
        load_spec(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_the_config_is_found_beside_the_spec_first(tmp_path):
    (tmp_path / "flexible_joint.yaml").write_text("planner_node:\n  ros__parameters:\n    model: mass_spring\n")
    with pytest.raises(ConfigError):  # the file beside the spec is taken (and is not a flexible joint config)
        load_spec(_spec(tmp_path, BASE))
