#!/usr/bin/env bash
# Learning curves of pigoal and the PyTorch reference (bench/reference/pigoal_reference.py) on
# the same export, seed by seed: greedy success on the same evaluation episodes (every goal
# commanded equally, starts from pigoal's evaluation seed) every LOG steps, and the ε-greedy
# training success of the last 100 episodes. Prints one line per seed and step, then the mean
# ± sample standard deviation of each side at every step and the difference in units of its
# standard error, and last the one test of the comparison: each seed's mean greedy success over
# all evaluations (the area under its learning curve), pigoal against PyTorch, in standard errors
# (|d| < 2: within seed noise). The evaluations of one seed are correlated, so the per-step
# differences are not independent tests; the per-seed mean is one.
#
#   PYTHON=/path/to/python-with-torch bench/learning-compare.sh [METHOD] [ENV] [PRESET] [STEPS] [SEEDS] [LOG] [FIRST]
#
# Runs seeds FIRST .. FIRST + SEEDS - 1 (FIRST defaults to 0): fresh seeds for a comparison
# that must not reuse the seeds of an earlier one. LAYOUT_SEED picks the world's layout (the
# preset's default, layout 0, when unset): a tuning layout keeps the study's own out of it.
set -euo pipefail
cd "$(dirname "$0")/.."
METHOD=${1:-dqn} ENV=${2:-object-manipulation} PRESET=${3:-tiny} STEPS=${4:-5000} SEEDS=${5:-4} LOG=${6:-1000}
FIRST=${7:-0}
PIGOAL=${PIGOAL_BIN:-target/release/pigoal}
PYTHON=${PYTHON:-python3}
EPISODES=200
layout=()
[ -z "${LAYOUT_SEED:-}" ] || layout=(--layout-seed "$LAYOUT_SEED")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$PIGOAL" env export --env "$ENV" --preset "$PRESET" "${layout[@]}" --out "$work/mdp.npz" > /dev/null
echo "learning: $METHOD on $ENV / $PRESET${LAYOUT_SEED:+ (layout seed $LAYOUT_SEED)}, $STEPS steps, seeds $FIRST..$((FIRST + SEEDS - 1)), greedy evaluation of $EPISODES episodes every $LOG steps"
for seed in $(seq "$FIRST" $((FIRST + SEEDS - 1))); do
  "$PIGOAL" train --env "$ENV" --preset "$PRESET" "${layout[@]}" --method "$METHOD" --seed "$seed" --steps "$STEPS" \
    --eval-interval "$LOG" --log-interval "$LOG" --eval-episodes "$EPISODES" --checkpoint-interval 1000000000 \
    --out "$work/pigoal-$seed" > /dev/null
  # metrics.csv: env_steps, episodes, train_success_rate, eval_success_rate, ...
  awk -F, -v seed="$seed" 'NR > 1 && $4 != "" {print "pigoal", seed, $1, $4, $3}' "$work/pigoal-$seed/metrics.csv"
  "$PYTHON" bench/reference/pigoal_reference.py --export "$work/mdp.npz" --method "$METHOD" --seed "$seed" \
    --steps "$STEPS" --log-interval "$LOG" --eval-episodes "$EPISODES" \
    | awk -v seed="$seed" '$1 == "steps" {print "torch", seed, $2, $8, $6}'
done | tee "$work/rows"
echo "side   steps  eval mean ± sd     train mean ± sd"
awk -v every="$LOG" '
  # Both log at the first multiple of the 8 environments past each interval: pair them by interval.
  { i = int(($3 + 7) / every); k = $1 " " i; n[k]++; e[k] += $4; ee[k] += $4 * $4; t[k] += $5; tt[k] += $5 * $5
    if (i > last) last = i }
  function sd(sum, squares, count) { return count > 1 ? sqrt(((squares - sum * sum / count) / (count - 1)) > 0 ? (squares - sum * sum / count) / (count - 1) : 0) : 0 }
  END {
    for (i = 1; i <= last; i++) {
      p = "pigoal " i; q = "torch " i
      if (!n[p] || !n[q]) continue
      printf "pigoal %6d  %.3f ± %.3f      %.3f ± %.3f\n", i * every, e[p] / n[p], sd(e[p], ee[p], n[p]), t[p] / n[p], sd(t[p], tt[p], n[p])
      printf "torch  %6d  %.3f ± %.3f      %.3f ± %.3f\n", i * every, e[q] / n[q], sd(e[q], ee[q], n[q]), t[q] / n[q], sd(t[q], tt[q], n[q])
      d = e[p] / n[p] - e[q] / n[q]; se = sqrt(sd(e[p], ee[p], n[p]) ^ 2 / n[p] + sd(e[q], ee[q], n[q]) ^ 2 / n[q])
      if (se > 0) printf "       greedy difference pigoal - torch %+.3f: %.1f standard errors\n", d, d / se
    }
  }' "$work/rows"
# Each seed's mean over its evaluations, then the two sides' means and standard errors.
awk '
  { key = $1 " " $2; sum[key] += $4; count[key]++ }
  END {
    for (key in sum) { split(key, part, " "); v = sum[key] / count[key]; s[part[1]] += v; ss[part[1]] += v * v; m[part[1]]++ }
    for (side in m) { mean[side] = s[side] / m[side]; var[side] = m[side] > 1 ? (ss[side] - s[side] * s[side] / m[side]) / (m[side] - 1) : 0 }
    if (!m["pigoal"] || !m["torch"]) exit
    d = mean["pigoal"] - mean["torch"]; se = sqrt(var["pigoal"] / m["pigoal"] + var["torch"] / m["torch"])
    printf "per-seed mean greedy success over the evaluations: pigoal %.3f (%d seeds), torch %.3f (%d seeds)", mean["pigoal"], m["pigoal"], mean["torch"], m["torch"]
    if (se > 0) printf ", difference %+.3f: %.1f standard errors", d, d / se
    printf "\n"
  }' "$work/rows"
