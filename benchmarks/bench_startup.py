"""Start-up benchmark: what a command costs before it does anything; to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_startup.py [--runs 7]

Median wall of ``robust-planner --version``, ``--help`` and ``plan --help`` (the console script, a new
interpreter each), against a bare start of the venv's Python (``python -c pass``); and the first plan of a
user's model file with an empty derived-code cache (:data:`COLD`), with the project's share of it. The parser imports only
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


COLD = [  # (config, its model file, what it is)
    ("test/models/two_link_vertical.yaml", "test/models/two_link_elastic.py",
     "two-link elastic arm under gravity, 8 states, M(q), nominal"),
    ("examples/double_pendulum_crane.yaml", "examples/double_pendulum_crane.py", "double-pendulum crane, 6 states"),
    ("test/models/gantry_crane.yaml", "test/models/gantry_crane.py", "gantry crane, 4 states"),
    ("test/models/belt_drive.yaml", "test/models/belt_drive_model.py", "belt drive with joint limits, 4 states"),
]
"""The first plan of a user's model file, as `robust-planner plan CONFIG` makes it with an empty derived-code
cache (its own folder per run), and the same plan again with that cache filled."""


def _cold(config: str, runs: int, tmp: Path) -> tuple[float, float]:
    """Median walls of the plan with an empty cache and with the cache it filled."""
    import os

    cold, warm = [], []
    for i in range(runs):
        env = {**os.environ, "ROBUST_PLANNER_CACHE_DIR": str(tmp / f"cache{i}_{Path(config).stem}")}
        for walls in (cold, warm):
            t0 = time.perf_counter()
            subprocess.run([SCRIPT, "plan", config, "--out", str(tmp / "plan.json")], capture_output=True,
                           check=True, cwd=ROOT, env=env)
            walls.append(time.perf_counter() - t0)
    return statistics.median(cold), statistics.median(warm)


def _model_import(model_file: str, runs: int) -> float:
    """Median wall of a fresh interpreter that only runs the model file (sympy and the model's expressions)."""
    code = "import runpy, sys; runpy.run_path(sys.argv[1], run_name='model')"
    return wall([sys.executable, "-c", code, model_file], runs)


def cold_rows(runs: int) -> list[str]:
    import tempfile

    bare = wall([sys.executable, "-c", "pass"], runs)
    rows = ["| config (model) | cold plan wall (s) | model file alone (s) | the project's share (s) | "
            "again, cache filled (s) |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as d:
        for config, model_file, what in COLD:
            cold, warm = _cold(config, runs, Path(d))
            own = _model_import(model_file, runs)
            rows.append(f"| `{config}` ({what}) | {cold:.2f} | {own:.2f} | {cold - own - bare:.2f} | {warm:.2f} |")
    return rows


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
    body += ["", "### The first plan of a user's model", "",
             f"`robust-planner plan CONFIG --out plan.json`, a new interpreter each, median of {min(runs, 3)} runs: "
             "cold with an empty derived-code cache (a folder of its own per run: the symbolic derivation and "
             "the compilation of the canonical system), then again with the cache that run filled. The project's "
             "share is the cold wall less a bare interpreter and less a fresh interpreter that only runs the "
             "model file (its sympy import and expressions).", "", *cold_rows(min(runs, 3))]
    write_section("startup", ["## Start-up of the command line", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    main()
