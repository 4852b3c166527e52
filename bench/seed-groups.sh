#!/usr/bin/env bash
# Seeds trained as one computation (`pigoal train --seeds 0..S`) against the same S runs as
# separate processes, JOBS at a time with THREADS threads each (what `pigoal sweep --jobs`
# runs), side by side on this machine: wall-clock seconds of each and their ratio, and the
# peak resident memory of the group per seed against one separate run's.
#
#   bench/seed-groups.sh [METHOD] [ENV] [PRESET] [STEPS] [SEEDS] [JOBS] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/.."
METHOD=${1:-dqn} ENV=${2:-object-manipulation} PRESET=${3:-small} STEPS=${4:-5000} SEEDS=${5:-10}
JOBS=${6:-2} THREADS=${7:-1}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
flags=(--env "$ENV" --preset "$PRESET" --method "$METHOD" --steps "$STEPS")

start=$(date +%s.%N)
/usr/bin/time -f "%M" -o "$work/group.mem" "$PIGOAL" train "${flags[@]}" --seeds "0..$SEEDS" --out "$work/group" > /dev/null
group=$(echo "$(date +%s.%N) - $start" | bc)

start=$(date +%s.%N)
seq 0 $((SEEDS - 1)) | RAYON_NUM_THREADS=$THREADS xargs -P "$JOBS" -I{} \
  /usr/bin/time -f "%M" -o "$work/alone-{}.mem" "$PIGOAL" train "${flags[@]}" --seed {} --out "$work/alone-{}" > /dev/null
alone=$(echo "$(date +%s.%N) - $start" | bc)

group_mb=$(echo "$(cat "$work/group.mem") / 1024 / $SEEDS" | bc -l)
alone_mb=$(echo "$(cat "$work"/alone-*.mem | sort -n | tail -1) / 1024" | bc -l)
printf "%s %s/%s %d steps, %d seeds: grouped %.1f s, separate (%d jobs x %d threads) %.1f s, speed-up %.2f; peak MB per seed %.0f grouped, %.0f separate\n" \
  "$METHOD" "$ENV" "$PRESET" "$STEPS" "$SEEDS" "$group" "$JOBS" "$THREADS" "$alone" "$(echo "$alone / $group" | bc -l)" \
  "$group_mb" "$alone_mb"
