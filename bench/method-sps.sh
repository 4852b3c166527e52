#!/usr/bin/env bash
# Training speed of each method: environment steps per second (SPS) of `pigoal train`, one
# method at a time on an otherwise idle machine, as `metrics.csv` reports it.
#
#   bench/method-sps.sh [PRESET] [STEPS] [METHOD...]
#
# SPS is the median over the logging intervals after the first (which holds the steps before
# `learning_starts`, without updates) and before the last (which holds the final evaluation).
# Defaults: preset small, 4,000 steps, the six methods of Table I.
# PIGOAL_DEVICE picks the backend (default flex); PIGOAL_BIN a prebuilt binary, e.g. one built
# with `--features libtorch` (default: this checkout's release build).
set -euo pipefail
cd "$(dirname "$0")/.."

preset=${1:-small}
steps=${2:-4000}
shift $(( $# < 2 ? $# : 2 ))
methods=("$@")
[ ${#methods[@]} -gt 0 ] || methods=(pi-goal dqn vae rad curl ib)

device=${PIGOAL_DEVICE:-flex}
if [ -z "${PIGOAL_BIN:-}" ]; then
  cargo build --release -q -p pigoal
  PIGOAL_BIN=target/release/pigoal
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "# $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores"
echo "# object-manipulation/$preset, $steps steps, log interval 500, device $device, $(date -u +%FT%TZ)"
printf '%-20s %8s %8s\n' method sps wall_s
for method in "${methods[@]}"; do
  start=$(date +%s)
  "$PIGOAL_BIN" train --device "$device" --preset "$preset" --method "$method" --steps "$steps" \
    --log-interval 500 --eval-interval 1000000000 --eval-episodes 8 \
    --out "$work/$method" > "$work/$method.log"
  wall=$(( $(date +%s) - start ))
  sps=$(awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "sps") c = i } NR > 2 { print $c }' \
      "$work/$method/metrics.csv" | sed '$d' | sort -g |
    awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }')
  printf '%-20s %8.1f %8d\n' "$method" "$sps" "$wall"
done
