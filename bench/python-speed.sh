#!/usr/bin/env bash
# Training from Python against the command line on the same world: env steps per second of a
# whole run of each, alternately, and their ratio (issue 45 asks Python for at least 2/3).
#
#   bench/python-speed.sh [ENV] [STEPS] [PAIRS] [METHOD...]
#
# The world is `pigoal env export --env ENV --preset small`; the command line trains on it as
# `--env file:WORLD.npz`, Python as `pigoal.make(METHOD, pigoal_env.PigoalVectorEnv(WORLD, 8))`
# (the command line's 8 environments), both on one thread (RAYON_NUM_THREADS=1), both timed
# from the first step to the end of `learn` / the run (updates included; the command line's
# final evaluation of 8 episodes included, Python's none). Defaults: object-manipulation,
# 3,000 steps, 3 pairs, dqn and pi-goal. Needs the installed package (python3 -m pip install
# ./python) and this checkout's release build (PIGOAL_BIN names another). Run it on a quiet
# machine and compare only within one run.
set -euo pipefail
cd "$(dirname "$0")/.."
env=${1:-object-manipulation}
steps=${2:-3000}
pairs=${3:-3}
shift $(( $# < 3 ? $# : 3 ))
methods=("$@")
[ ${#methods[@]} -gt 0 ] || methods=(dqn pi-goal)
if [ -z "${PIGOAL_BIN:-}" ]; then
  cargo build --release -q -p pigoal
  PIGOAL_BIN=target/release/pigoal
fi
PYTHON=${PYTHON:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$PIGOAL_BIN" env export --env "$env" --preset small --out "$work/world.npz" > /dev/null
export RAYON_NUM_THREADS=1

cli_sps() {
  rm -rf "$work/run"
  "$PIGOAL_BIN" train --env "file:$work/world.npz" --method "$1" --seed 100 --steps "$steps" \
    --log-interval "$steps" --eval-interval 1000000000 --eval-episodes 8 --out "$work/run" > "$work/log" 2>&1 \
    || { cat "$work/log" >&2; exit 1; }
  grep -o '[0-9.]* env steps/s' "$work/log" | tail -1 | cut -d' ' -f1
}

python_sps() {
  (cd "$work" && "$PYTHON" - "$1" "$steps" <<'PY'
import sys, time
import pigoal, pigoal_env
method, steps = sys.argv[1], int(sys.argv[2])
model = pigoal.make(method, pigoal_env.PigoalVectorEnv("world.npz", 8), seed=100, verbose=0)
began = time.perf_counter()
model.learn(steps)
print(f"{steps / (time.perf_counter() - began):.1f}")
PY
  )
}

echo "# $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores, $(date -u +%FT%TZ)"
echo "# $env small as a world file, $steps steps, one thread, seed 100; $("$PIGOAL_BIN" --version | head -1)"
printf '%-10s %4s %9s %12s %6s\n' method pair cli_sps python_sps ratio
for method in "${methods[@]}"; do
  ratios=()
  for pair in $(seq 1 "$pairs"); do
    a=$(cli_sps "$method")
    b=$(python_sps "$method")
    ratio=$(echo "$b / $a" | bc -l)
    ratios+=("$ratio")
    printf '%-10s %4d %9.1f %12.1f %6.2f\n' "$method" "$pair" "$a" "$b" "$ratio"
  done
  printf '%-10s median ratio %.2f\n' "$method" "$(printf '%s\n' "${ratios[@]}" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }')"
done
