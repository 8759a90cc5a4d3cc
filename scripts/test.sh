#!/usr/bin/env bash
# Every test: create the venv if needed, install, run pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_venv.sh
exec .venv/bin/python -m pytest test "$@"
