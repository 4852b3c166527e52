#!/usr/bin/env bash
# Deletes the checkpoints of the second edition's finished runs (study/second/): each run writes
# one every 10,000 steps (about 40 MB each for an image benchmark), which the finished run no
# longer needs: its metrics and evaluations are what the study keeps (study/add-finished.sh), and
# no second-edition figure reads a checkpoint. A run still going keeps its checkpoints, so that it
# resumes. Run it beside add-finished.sh while the sweeps run: a stage of 160 runs otherwise
# fills tens of gigabytes. The first edition's Fig. 4 checkpoints (study/) are not touched.
set -euo pipefail
cd "$(dirname "$0")/.."
pruned=0
for status in study/second/*/*/runs/*/status.json; do
  [ -f "$status" ] || continue
  grep -q '"state": *"finished"' "$status" || continue
  checkpoints=$(dirname "$status")/checkpoints
  [ -d "$checkpoints" ] || continue
  rm -rf "$checkpoints"
  pruned=$((pruned + 1))
done
echo "deleted the checkpoints of $pruned finished runs"
