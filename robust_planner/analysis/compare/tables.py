"""The comparison as a markdown table (compare.md)."""
from __future__ import annotations

import math
from typing import Sequence



from .findings import Comparison, INSENSITIVE




def _num(x: float, fmt: str) -> str:
    return "—" if not math.isfinite(x) else format(x, fmt)


def to_markdown(comparisons: Sequence[Comparison], findings: Sequence[str], title: str = "") -> str:
    """The comparison as markdown: a summary table per basis and mode, the findings, the sweeps."""
    lines = [f"# {title or 'Robustness comparison'}", ""]
    for c in comparisons:
        what = f"{c.target:g} s" if c.basis == "equal duration" else f"peak effort {c.target:g}"
        lines += [f"## {c.model}, {c.mode} mode, {c.basis} ({what})", "",
                  f"Worst case over the requested range, {c.range_text}; "
                  f"insensitivity: {c.param} range where every joint's peak residual stays below "
                  f"{INSENSITIVE * 100:g} % of its largest excursion during the move (each in its own unit).", "",
                  "| command | duration [s] | peak effort | cost ∫u²/2 dt | worst residual energy | at "
                  f"{c.param} | worst p2p | insensitivity | width | note |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for m in c.metrics:
            ins = "none" if m.insensitivity is None else f"{m.insensitivity[0]:.3f} – {m.insensitivity[1]:.3f}"
            lines.append(f"| {m.name} | {_num(m.duration, '.3f')} | {_num(m.peak_effort, '.3f')} | "
                         f"{_num(m.cost, '.4g')} | {_num(m.worst_energy, '.3e')} | {_num(m.worst_at, '.3g')} | "
                         f"{_num(m.worst_peak_to_peak, '.4f')} | {ins} | {m.insensitivity_width:.3f} | {m.note} |")
        lines.append("")
    if findings:
        lines += ["## Findings", ""] + [f"- {f}" for f in findings] + [""]
    for c in comparisons:
        names = [m.name for m in c.metrics if m.duration == m.duration]
        lines += [f"### Residual energy / peak-to-peak across {c.param}: {c.mode} mode, {c.basis}", "",
                  f"| {c.param} | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        rows = [m for m in c.metrics if m.duration == m.duration]
        for i, v in enumerate(c.metrics[0].values):
            lines.append(f"| {v:.4g} | " + " | ".join(
                f"{m.residual_energy[i]:.2e} / {m.peak_to_peak[i]:.4f}" for m in rows) + " |")
        lines.append("")
    return "\n".join(lines)
