#!/usr/bin/env bash
# The main job: the ROS demo (recorder + planner + simulated k = 1.3 flexible joint, nominal then robust
# move), the offline report of its bag,
# then the paper's robust, torque-limited plan through the command line, with its files.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_venv.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
mkdir -p out
bag="out/demo_$(date +%Y%m%d_%H%M%S)"
.venv/bin/robust-planner demo --bag "$bag"
echo
.venv/bin/robust-planner report "$bag" --out out/demo_report
echo
.venv/bin/robust-planner plan config/flexible_joint.yaml --robust k --duration 3.75 --effort-limit 2.5 \
  --out out/robust_plan.json --csv out/robust_plan.csv --plot out/robust_plan.png
.venv/bin/robust-planner evaluate out/robust_plan.json --param k --range 0.7:1.3:13 \
  --out out/robust_eval.json --plot out/robust_eval.png
echo "wrote out/robust_plan.json, out/robust_plan.csv, out/robust_plan.png, out/robust_eval.json, out/robust_eval.png"
