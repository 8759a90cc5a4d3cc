"""compare's markdown: a table per comparison, the findings, the sweeps across the parameter."""
from robust_planner.analysis import compare as C
from robust_planner.analysis.compare.tables import to_markdown


def _metric(name, ins, energy):
    values = [0.8, 1.0, 1.2]
    return C.CommandMetrics(name, "torque", 3.0, 2.5, 1.0, values, [energy] * 3, [0.0] * 3, [0.0] * 3, energy, 1.2,
                            0.01, ins)


def test_the_markdown_has_a_table_per_comparison_the_findings_and_the_sweeps():
    comps = [C.Comparison("fj", "k", 1.0, "torque", "equal duration", 3.0,
                          [_metric("nominal", None, 1e-2), _metric("robust k", (0.7, 1.3), 1e-4)])]
    text = to_markdown(comps, ["robust k is robust"], "my title")
    lines = text.splitlines()
    assert lines[0] == "# my title" and "## fj, torque mode, equal duration (3 s)" in lines
    rows = [ln for ln in lines if ln.startswith("| nominal |") or ln.startswith("| robust k |")]
    assert len(rows) == 2 and "| 0.700 – 1.300 |" in rows[1] and "| none |" in rows[0]
    assert "- robust k is robust" in lines
    sweep = lines.index("### Residual energy / peak-to-peak across k: torque mode, equal duration")
    assert lines[sweep + 2] == "| k | nominal | robust k |" and lines[sweep + 4].startswith("| 0.8 | 1.00e-02 / 0.0000 |")
