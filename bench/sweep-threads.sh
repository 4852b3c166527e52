#!/usr/bin/env bash
# How many threads each run of a local sweep should get: the same sweep (`pigoal sweep --jobs
# JOBS`) run with every candidate RAYON_NUM_THREADS per run, side by side on this machine,
# wall-clock seconds of each. `pigoal sweep` gives each run max(1, cores / jobs) threads
# unless RAYON_NUM_THREADS is set; this is the measurement behind that default.
#
#   bench/sweep-threads.sh [METHODS] [ENV] [PRESET] [STEPS] [SEEDS] [JOBS] [THREAD_COUNTS]
set -euo pipefail
cd "$(dirname "$0")/.."
METHODS=${1:-dqn,pi-goal} ENV=${2:-object-manipulation} PRESET=${3:-small} STEPS=${4:-3000}
SEEDS=${5:-4} JOBS=${6:-2} THREAD_COUNTS=${7:-"1 2"}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for threads in $THREAD_COUNTS; do
  start=$(date +%s.%N)
  RAYON_NUM_THREADS=$threads "$PIGOAL" sweep --envs "$ENV" --presets "$PRESET" --methods "$METHODS" \
    --seeds "0..$SEEDS" --steps "$STEPS" --jobs "$JOBS" --out "$work/t$threads" > /dev/null
  printf "%s %s/%s %d steps x %d seeds, --jobs %d, %d threads per run: %.1f s\n" \
    "$METHODS" "$ENV" "$PRESET" "$STEPS" "$SEEDS" "$JOBS" "$threads" "$(echo "$(date +%s.%N) - $start" | bc)"
done
