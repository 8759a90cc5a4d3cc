#!/usr/bin/env bash
# Every test: create the venv if needed, install, run pytest (test/unit and test/integration).
# `scripts/test.sh --unit` runs only the fast tier: test/unit without the slow tests, on every core (no DDS, under a minute).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_venv.sh
if [ "${1:-}" = "--unit" ]; then
  shift
  exec .venv/bin/python -m pytest test/unit -m "not slow" -n auto "$@"
fi
exec .venv/bin/python -m pytest test "$@"
