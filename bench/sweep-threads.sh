#!/usr/bin/env bash
# How many runs a local sweep should run at once, and with how many threads each: the same
# sweep (`pigoal sweep --jobs J` with RAYON_NUM_THREADS=T) run for every JxT given, side by
# side on this machine, wall-clock seconds of each. `pigoal sweep` runs as many runs as there
# are cores, each with cores / jobs threads; this is the measurement behind those defaults.
#
#   bench/sweep-threads.sh [METHODS] [ENV] [PRESET] [STEPS] [SEEDS] ["2x1 2x2 1x2"]
set -euo pipefail
cd "$(dirname "$0")/.."
METHODS=${1:-dqn,pi-goal} ENV=${2:-object-manipulation} PRESET=${3:-small} STEPS=${4:-3000}
SEEDS=${5:-4} COMBINATIONS=${6:-"2x1 2x2 1x2"}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for combination in $COMBINATIONS; do
  jobs=${combination%x*} threads=${combination#*x}
  start=$(date +%s.%N)
  RAYON_NUM_THREADS=$threads "$PIGOAL" sweep --envs "$ENV" --presets "$PRESET" --methods "$METHODS" \
    --seeds "0..$SEEDS" --steps "$STEPS" --jobs "$jobs" --out "$work/$combination" > /dev/null
  printf "%s %s/%s %d steps x %d seeds, --jobs %d, %d threads per run: %.1f s\n" \
    "$METHODS" "$ENV" "$PRESET" "$STEPS" "$SEEDS" "$jobs" "$threads" "$(echo "$(date +%s.%N) - $start" | bc)"
done
