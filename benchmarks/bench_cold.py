"""Cold first plans: a fresh process and an empty derived-code cache, then the same again; ~2 min.

Run:  .venv/bin/python benchmarks/bench_cold.py

Each row is a ``robust-planner plan`` command in a new interpreter, with ``ROBUST_PLANNER_CACHE_DIR`` a new
empty folder: "cold" is its first run (the built-ins use the derived code shipped in the package, a user's
model is derived symbolically), "cached" a second run on the same cache. ``solve_time_s`` (from PLAN.json)
is the plan's time in the process, its derivation included; the wall time adds the interpreter start and
imports. Written to the ``cold`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import cli, generated_by, write_section  # noqa: E402

FJ_CFG = str(ROOT / "config" / "flexible_joint.yaml")
CRANE_CFG = str(ROOT / "test" / "models" / "gantry_crane.yaml")

CASES = [
    ("flexible joint (built-in), robust k, \\|u\\| ≤ 2.5, 3.75 s", [FJ_CFG, "--robust", "k", "--effort-limit", "2.5",
                                                                  "--duration", "3.75"]),
    ("crane (user model, 4 states), robust L, \\|F\\| ≤ 2, 4 s", [CRANE_CFG, "--robust", "L", "--effort-limit", "2",
                                                                 "--duration", "4"]),
    ("crane, two parameters L, m, \\|F\\| ≤ 2, 4 s", [CRANE_CFG, "--robust", "L,m", "--effort-limit", "2",
                                                   "--duration", "4"]),
    ("crane, two parameters L, M, no limit, 4 s", [CRANE_CFG, "--robust", "L,M", "--duration", "4"]),
    ("crane, robust L, \\|F\\| ≤ 2, duration auto", [CRANE_CFG, "--robust", "L", "--effort-limit", "2",
                                                  "--duration", "auto"]),
]


def run(args: list[str], cache: str) -> tuple[float, int, float]:
    wall, rc, _, data = cli(["plan", *args], {"ROBUST_PLANNER_CACHE_DIR": cache})
    return wall, rc, float(data.get("solve_time_s", float("nan")))


def main() -> None:
    rows = ["| request | exit | cold: solve_time_s | cold: wall (s) | cached: solve_time_s | cached: wall (s) |",
            "|---|---|---|---|---|---|"]
    for label, args in CASES:
        with tempfile.TemporaryDirectory() as cache:
            cw, rc, cs = run(args, cache)
            ww, rc2, ws = run(args, cache)
        rows.append(f"| {label} | {rc}/{rc2} | {cs:.2f} | {cw:.2f} | {ws:.2f} | {ww:.2f} |")
    body = [generated_by("bench_cold.py"), "",
            "## Cold first plans", "", *rows]
    write_section("cold", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
