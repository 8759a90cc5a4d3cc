"""Start-up benchmark: what a command costs before it does anything; to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_startup.py [--runs 7]

Median wall of ``robust-planner --version``, ``--help`` and ``plan --help`` (the console script, a new
interpreter each), against a bare start of the venv's Python (``python -c pass``). The parser imports only
the subcommands' argument code; what a command needs to work (numpy, scipy, sympy, the planner) is imported
when it runs.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

from bench_core import write_section  # noqa: E402

SCRIPT = str(Path(sys.executable).with_name("robust-planner"))


def wall(argv: list[str], runs: int) -> float:
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=True, cwd=ROOT)
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=7)
    runs = ap.parse_args().runs
    rows = [("`python -c pass` (the venv's interpreter alone)", [sys.executable, "-c", "pass"]),
            ("`robust-planner --version`", [SCRIPT, "--version"]),
            ("`robust-planner --help`", [SCRIPT, "--help"]),
            ("`robust-planner plan --help`", [SCRIPT, "plan", "--help"])]
    body = [f"Median of {runs} runs each, a new interpreter every time (`benchmarks/bench_startup.py`, generated "
            f"{time.strftime('%Y-%m-%d')}).", "", "| command | wall (s) |", "|---|---|"]
    body += [f"| {label} | {wall(argv, runs):.3f} |" for label, argv in rows]
    write_section("startup", ["## Start-up of the command line", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    main()
