#!/usr/bin/env bash
# Lint and types: ruff over everything, mypy over the package (strict for the numerical core; see pyproject.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_venv.sh
.venv/bin/ruff check robust_planner test benchmarks launch examples
.venv/bin/mypy robust_planner
