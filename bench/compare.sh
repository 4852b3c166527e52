#!/usr/bin/env bash
# pigoal against the CleanRL-style PyTorch reference (bench/reference/pigoal_reference.py), DQN
# and PI-Goal, on the very same export of a benchmark, alternately (pigoal, PyTorch, pigoal, ...),
# and the ratio pigoal / PyTorch per pair with the median per method. Both run end to end as processes, timed
# from start to exit (set-up included; pigoal's run also makes one 8-episode evaluation and a
# final checkpoint), for end-to-end SPS; updates per second and the mean latency of one batched
# action selection as each reports them; peak resident memory from /usr/bin/time.
#
#   PYTHON=/path/to/python-with-torch bench/compare.sh [ENV] [PRESET] [STEPS] [PAIRS] [METHODS]
#
# METHODS is a comma-separated list (default dqn,pi-goal); PIGOAL_BIN picks another pigoal build
# and PIGOAL_DEVICE its --device (default flex).
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${1:-object-manipulation} PRESET=${2:-tiny} STEPS=${3:-3000} PAIRS=${4:-3} METHODS=${5:-dqn,pi-goal}
DEVICE=${PIGOAL_DEVICE:-flex}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
PYTHON=${PYTHON:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$PIGOAL" env export --env "$ENV" --preset "$PRESET" --out "$work/mdp.npz" > /dev/null
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores;" \
  "torch threads $("$PYTHON" -c 'import torch; print(torch.get_num_threads())'), torch $("$PYTHON" -c 'import torch; print(torch.__version__)');" \
  "pigoal $("$PIGOAL" --version | cut -d' ' -f2) --device $DEVICE, OMP_NUM_THREADS=${OMP_NUM_THREADS:-unset}"
echo "benchmark: $ENV / $PRESET, $STEPS environment steps, 8 environments, pigoal's defaults on both sides"
printf '%-8s %-5s %11s %10s %6s %12s %12s %12s %12s %10s %9s\n' method pair "pigoal SPS" "torch SPS" ratio \
  "pigoal upd/s" "torch upd/s" "pigoal act ms" "torch act ms" "pigoal MB" "torch MB"

timed() { # command... → "seconds peak_kb" on the last line of $work/time
  /usr/bin/time -f '%e %M' -o "$work/time" "$@" > "$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
  cat "$work/time"
}
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
summary=()
for method in ${METHODS//,/ }; do
  ratios=()
  for pair in $(seq 1 "$PAIRS"); do
    read -r p_seconds p_kb < <(timed "$PIGOAL" train --env "$ENV" --preset "$PRESET" --method "$method" --steps "$STEPS" \
      --device "$DEVICE" --eval-interval 1000000000 --eval-episodes 1 --checkpoint-interval 1000000000 \
      --out "$work/$method-run$pair")
    p_updates=$(grep -o '[0-9.]* updates/s' "$work/log" | cut -d' ' -f1)
    p_act=$(grep -o 'action selection [0-9.]* ms' "$work/log" | cut -d' ' -f3)
    read -r t_seconds t_kb < <(timed "$PYTHON" bench/reference/pigoal_reference.py --export "$work/mdp.npz" \
      --method "$method" --steps "$STEPS" --no-eval --log-interval 1000000000)
    t_updates=$(grep -o '"updates_per_second": [0-9.]*' "$work/log" | cut -d' ' -f2)
    t_act=$(grep -o '"action_latency_ms": [0-9.]*' "$work/log" | cut -d' ' -f2)
    p_sps=$(echo "$STEPS / $p_seconds" | bc -l)
    t_sps=$(echo "$STEPS / $t_seconds" | bc -l)
    ratio=$(echo "$p_sps / $t_sps" | bc -l)
    ratios+=("$ratio")
    printf '%-8s %-5s %11.1f %10.1f %6.2f %12.1f %12.1f %12.2f %12.2f %10d %9d\n' "$method" "$pair" "$p_sps" "$t_sps" \
      "$ratio" "$p_updates" "$t_updates" "$p_act" "$t_act" $((p_kb / 1024)) $((t_kb / 1024))
  done
  summary+=("$(printf 'median ratio pigoal / PyTorch, %s: %.2f' "$method" "$(printf '%s\n' "${ratios[@]}" | median)")")
done
printf '%s\n' "${summary[@]}"
