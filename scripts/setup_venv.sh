#!/usr/bin/env bash
# Create .venv (if missing) and install robust_planner with its pinned dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.installed-$(cat requirements.txt setup.py setup.cfg pyproject.toml | sha256sum | cut -c1-16)
if [ ! -f "$stamp" ]; then
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
  rm -f .venv/.installed-*
  touch "$stamp"
fi
# The typed interfaces (robust_planner_interfaces: PlanMotion, Move), compiled into the venv when their files
# changed (about 20 to 50 s; the nodes run without them and say so)
want=$(.venv/bin/python -c "from robust_planner.files.interfaces import fingerprint; print(fingerprint())")
have=$(cat .venv/share/robust_planner_interfaces/robust_planner.stamp 2>/dev/null || true)
if [ "$want" != "$have" ]; then
  .venv/bin/robust-planner build-interfaces
fi
