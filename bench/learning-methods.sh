#!/usr/bin/env bash
# Learning of several methods, over several seeds, with one or more pigoal builds side by side
# (for example the previous commit's binary and this one): every (build, method, seed) trains
# for STEPS steps with a greedy evaluation every STEPS/EVALS steps, JOBS runs at a time, and a
# table gives, per build, method and evaluation, the greedy success (mean ± sample sd over the
# seeds), the ε-greedy training success, and the mean of each logged loss over the interval.
#
#   bench/learning-methods.sh ENV PRESET STEPS "SEED..." "METHOD..." BIN...
#
# JOBS (default 2), EVALS (default 5) and OUT (the run directories; default a temporary one,
# removed at the end) are read from the environment. Runs are deterministic, so their
# metrics do not depend on what else the machine is doing.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=$1 PRESET=$2 STEPS=$3 SEEDS=$4 METHODS=$5
shift 5
BINS=("$@")
JOBS=${JOBS:-2} EVALS=${EVALS:-5}
INTERVAL=$((STEPS / EVALS))
if [ -z "${OUT:-}" ]; then OUT=$(mktemp -d); trap 'rm -rf "$OUT"' EXIT; fi
mkdir -p "$OUT"

for b in "${!BINS[@]}"; do
  for method in $METHODS; do
    for seed in $SEEDS; do
      dir="$OUT/bin$b-$method-s$seed"
      [ -f "$dir/metrics.csv" ] && grep -q "^$STEPS," "$dir/metrics.csv" 2>/dev/null && continue
      echo "${BINS[$b]} train --env $ENV --preset $PRESET --method $method --seed $seed --steps $STEPS" \
        "--eval-interval $INTERVAL --log-interval $INTERVAL --checkpoint-interval 1000000000 --out $dir"
    done
  done
done | xargs -P "$JOBS" -I{} sh -c 'rm -rf "$(echo "{}" | sed "s/.*--out //")"; {} > /dev/null 2>&1 || echo "failed: {}" >&2'

echo "learning: $ENV / $PRESET, $STEPS steps, seeds $SEEDS, greedy evaluation of 200 episodes every $INTERVAL steps"
for b in "${!BINS[@]}"; do
  for method in $METHODS; do
    echo "build $b (${BINS[$b]}), $method"
    for seed in $SEEDS; do
      # metrics.csv: env_steps, episodes, train_success_rate, eval_success_rate, ..., losses/NAME...
      awk -F, -v seed="$seed" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i ~ /^losses\//) name[i] = substr($i, 8); next }
        $4 != "" { losses = ""; for (i in name) losses = losses " " name[i] "=" $i
                   print seed, $1, $4, $3, losses }' "$OUT/bin$b-$method-s$seed/metrics.csv"
    done | awk '
      { k = $2; steps[k] = $2; n[k]++; e[k] += $3; ee[k] += $3 * $3; t[k] += $4
        for (i = 5; i <= NF; i++) { split($i, kv, "="); key = k SUBSEP kv[1]; sum[key] += kv[2]; names[kv[1]] = 1 } }
      END {
        for (k in steps) order[++m] = k
        for (i = 1; i <= m; i++) for (j = i + 1; j <= m; j++) if (order[j] + 0 < order[i] + 0) { x = order[i]; order[i] = order[j]; order[j] = x }
        for (i = 1; i <= m; i++) {
          k = order[i]; mean = e[k] / n[k]; var = n[k] > 1 ? (ee[k] - e[k] * e[k] / n[k]) / (n[k] - 1) : 0
          line = sprintf("  %7d  greedy %.3f ± %.3f  train %.3f ", steps[k], mean, sqrt(var > 0 ? var : 0), t[k] / n[k])
          for (name in names) line = line sprintf(" %s %.4g", name, sum[k SUBSEP name] / n[k])
          print line
        }
      }'
  done
done
