#!/usr/bin/env bash
# The main job: plan the paper's robust, torque-limited flexible-joint move and show what it does.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_venv.sh
mkdir -p out
.venv/bin/robust-planner plan config/flexible_joint.yaml --robust k --duration 3.75 --effort-limit 2.5 \
  --out out/robust_plan.json --csv out/robust_plan.csv --plot out/robust_plan.png
.venv/bin/robust-planner evaluate out/robust_plan.json --param k --range 0.7:1.3:13 \
  --out out/robust_eval.json --plot out/robust_eval.png
echo "wrote out/robust_plan.json, out/robust_plan.csv, out/robust_plan.png, out/robust_eval.json, out/robust_eval.png"
