#!/usr/bin/env bash
# Algorithm 1 against the first edition's joint update and DQN, and Algorithm 1's two Adam
# choices (an Adam per step, as PI-SAC and CURL; or one Adam state per parameter), on a tuning
# layout (layout seed 1, never the study's 0) with seeds 100-102 (never the study's 0-9):
#
#   results/algorithm-1/run.sh BIN ENV STEPS ARM...
#
# ARM is `METHOD` or `METHOD:shared` (step_optimizers = "shared"). Each arm trains its three
# seeds as one grouped computation (`--seeds`), into results/algorithm-1/ENV/ARM/, checkpointed every
# 2,000 steps so that a stopped arm resumes where it was (`--resume`); an arm whose
# three runs are finished is skipped. A greedy evaluation of 200 episodes every 2,000 steps.
# results/algorithm-1/summary.py prints the tables of README.md from the runs.
set -euo pipefail
bin=$1 env=$2 steps=$3
shift 3
here=$(cd "$(dirname "$0")" && pwd)
for arm in "$@"; do
  method=${arm%%:*}
  sets=()
  [[ $arm == *:shared ]] && sets=(--set step_optimizers=shared)
  out="$here/$env/${arm/:/-}"
  if [[ $(grep -l '"finished"' "$out"/*/status.json 2>/dev/null | wc -l) == 3 ]]; then
    echo "$env $arm: finished"; continue
  fi
  mkdir -p "$out"
  RAYON_NUM_THREADS=1 "$bin" train --env "$env" --preset small --layout-seed 1 --method "$method" \
    --seeds 100,101,102 --steps "$steps" --eval-interval 2000 --log-interval 2000 \
    --checkpoint-interval 2000 --out "$out" --resume "${sets[@]}" > "$out/train.log" 2>&1
  echo "$env $arm: done"
done
