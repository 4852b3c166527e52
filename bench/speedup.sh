#!/usr/bin/env bash
# The speed-up of one build over another: whole training runs on one thread, the old and the new
# binary alternately, each pair's ratio new / old and the median per benchmark and method.
#
#   bench/speedup.sh OLD_BIN NEW_BIN [STEPS] [PAIRS] [ENV...]
#
# Each run is `pigoal train --preset small --steps STEPS` (default 3,000) with RAYON_NUM_THREADS=1,
# no evaluation until the last step (8 episodes), timed by the run itself from its first step to
# its end (the `finished:` line: env steps per second of the whole run, updates and the final
# evaluation included). PAIRS (default 3) old/new pairs per method, alternating so that a noisy
# neighbour slows both alike. ENV defaults to object-manipulation, object-search and embodied-qa.
# A METHOD of the form OLD:NEW runs OLD on the old binary and NEW on the new one (PI-Goal's
# first-edition update was `pi-goal` before it was `pi-goal-joint`); METHODS overrides the list.
# Run it on a quiet machine: nothing else CPU-heavy, and compare only within one run of this script.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bench/speedup.sh OLD_BIN NEW_BIN [STEPS] [PAIRS] [ENV...]" >&2; exit 2; }
old=$1 new=$2 steps=${3:-3000} pairs=${4:-3}
shift $(( $# < 4 ? $# : 4 ))
envs=("$@")
[ ${#envs[@]} -gt 0 ] || envs=(object-manipulation object-search embodied-qa)
read -r -a methods <<< "${METHODS:-dqn rad ib vae curl pi-goal pi-goal:pi-goal-joint}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# env steps/s of one whole run of BIN training METHOD on ENV.
sps() {
  local bin=$1 env=$2 method=$3
  rm -rf "$work/run"
  RAYON_NUM_THREADS=1 "$bin" train --env "$env" --preset small --method "$method" --seed 100 \
    --steps "$steps" --log-interval "$steps" --eval-interval 1000000000 --eval-episodes 8 \
    --out "$work/run" > "$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
  grep -o '[0-9.]* env steps/s' "$work/log" | tail -1 | cut -d' ' -f1
}
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

echo "# $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores, $(date -u +%FT%TZ)"
echo "# old: $old ($("$old" --version 2>/dev/null | head -1)), new: $new ($("$new" --version 2>/dev/null | head -1))"
echo "# preset small, $steps steps, one thread, seed 100"
printf '%-20s %-22s %4s %9s %9s %6s\n' env method pair old_sps new_sps ratio
summary=()
for env in "${envs[@]}"; do
  for arm in "${methods[@]}"; do
    old_method=${arm%%:*} new_method=${arm##*:}
    ratios=()
    for pair in $(seq 1 "$pairs"); do
      a=$(sps "$old" "$env" "$old_method")
      b=$(sps "$new" "$env" "$new_method")
      ratio=$(echo "$b / $a" | bc -l)
      ratios+=("$ratio")
      printf '%-20s %-22s %4d %9.1f %9.1f %6.2f\n' "$env" "$arm" "$pair" "$a" "$b" "$ratio"
    done
    summary+=("$(printf '%-20s %-22s median ratio %.2f' "$env" "$arm" "$(printf '%s\n' "${ratios[@]}" | median)")")
  done
done
printf '%s\n' "${summary[@]}"
