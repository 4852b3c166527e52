#!/usr/bin/env bash
# The speeds `pigoal sweep --dry-run` estimates from when a sweep has measured none itself:
# environment steps per second of each method on each benchmark preset, one thread per run,
# JOBS runs at a time (as `pigoal sweep --jobs 2` runs them on 2 cores), over the rows after
# learning starts (evaluation included). Writes the table to stdout.
#
#   bench/measure-speeds.sh [METHODS] [ENV/PRESET,...] [STEPS] [JOBS] > crates/pigoal/src/measured_speeds/MACHINE.tsv
set -euo pipefail
cd "$(dirname "$0")/.."
METHODS=${1:-dqn,vae,rad,curl,ib,pi-goal}
TARGETS=${2:-object-manipulation/tiny,object-manipulation/small,object-search/small,embodied-qa/small}
STEPS=${3:-3000} JOBS=${4:-2}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
jobs=()
for target in ${TARGETS//,/ }; do
  for method in ${METHODS//,/ }; do
    jobs+=("${target%/*} ${target#*/} $method")
  done
done
printf '%s\n' "${jobs[@]}" | RAYON_NUM_THREADS=1 xargs -P "$JOBS" -L 1 sh -c \
  '"$0" train --env "$1" --preset "$2" --method "$3" --steps '"$STEPS"' --log-interval 500 --out '"$work"'/"$1-$2-$3" > /dev/null' "$PIGOAL"
echo "# env_steps_per_second, one thread per run, $JOBS runs at a time, rows after step 1000 of $STEPS"
echo "# measured $(date -u +%F) by bench/measure-speeds.sh"
# The machine in the words of provenance.json's "machine", which `--dry-run` compares it with.
cores=$(nproc)
echo "# machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $cores core$([ "$cores" = 1 ] || echo s)"
for job in "${jobs[@]}"; do
  read -r env preset method <<< "$job"
  awk -F, -v env="$env" -v preset="$preset" -v method="$method" \
    'NR > 1 && $1 > 1000 { steps += $1 - last; secs += ($1 - last) / $8 } { if (NR > 1) last = $1 }
     END { printf "%s\t%s\t%s\t%.1f\n", env, preset, method, steps / secs }' "$work/$env-$preset-$method/metrics.csv"
done
