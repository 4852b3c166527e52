#!/usr/bin/env bash
# The roofline of one round of updates: for each benchmark and method, a one-thread training run
# reports what its rounds cost on average (`pigoal train`'s `rounds:` line: matmul FLOPs forward
# and backward, counted from the layer shapes and the distinct inputs actually encoded; the bytes
# Adam reads and writes; the time of the losses' forward passes, of the backward passes and of
# the Adam steps). Each part's limit is its work at the core's measured peak (the `peak` example:
# a 1024³ matmul, and a read-and-write stream), and its share is that limit over its time.
#
#   bench/roofline.sh [BIN] [STEPS] [ENV...]
#
# BIN defaults to this checkout's release build, STEPS to 2,000 (`small` presets, whose learning
# starts at step 500), ENV to object-manipulation, object-search and embodied-qa; METHODS
# overrides the six methods of Table I. Prints a Markdown table (docs/performance.md).
# Run it on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/pigoal} steps=${2:-2000}
shift $(( $# < 2 ? $# : 2 ))
envs=("$@")
[ ${#envs[@]} -gt 0 ] || envs=(object-manipulation object-search embodied-qa)
read -r -a methods <<< "${METHODS:-dqn rad ib vae curl pi-goal}"
[ "$bin" != target/release/pigoal ] || cargo build --release -q -p pigoal
peak=$(RAYON_NUM_THREADS=1 cargo run --release -q -p pigoal-agents --example peak)
gflops=$(awk '$1 == "matmul_gflops" { print $2 }' <<< "$peak")
gbs=$(awk '$1 == "bandwidth_gbs" { print $2 }' <<< "$peak")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "# $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), one thread, $(date -u +%FT%TZ), $("$bin" --version | head -1)"
echo "# peak: matmul $gflops GFLOP/s, memory $gbs GB/s (read + write); preset small, $steps steps, seed 100"
echo
echo "| benchmark | method | forward MFLOP | backward MFLOP | Adam MB | losses ms (share) | backward ms (share) | Adam ms (share) | round ms (share) | env steps/s |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for env in "${envs[@]}"; do
  for method in "${methods[@]}"; do
    rm -rf "$work/run"
    RAYON_NUM_THREADS=1 "$bin" train --env "$env" --preset small --method "$method" --seed 100 \
      --steps "$steps" --log-interval "$steps" --eval-interval 1000000000 --eval-episodes 8 \
      --out "$work/run" > "$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
    sps=$(grep -o '[0-9.]* env steps/s' "$work/log" | tail -1 | cut -d' ' -f1)
    grep '^rounds:' "$work/log" | tr -s ' ' | awk -v env="$env" -v method="$method" -v peak="$gflops" \
      -v bw="$gbs" -v sps="$sps" '{
        for (i = 1; i <= NF; i++) {
          if ($i == "forward") fwd = $(i + 1); if ($i == "backward" && $(i + 2) == "MFLOP,") bwd = $(i + 1)
          if ($i == "Adam" && $(i + 2) == "MB") mb = $(i + 1); if ($i == "losses") tl = $(i + 1)
          if ($i == "backward" && $(i + 2) == "ms,") tb = $(i + 1); if ($i == "Adam" && $(i + 2) == "ms") ta = $(i + 1)
        }
        lf = fwd / peak; lb = bwd / peak; la = mb / bw   # limits in ms: MFLOP / (GFLOP/s), MB / (GB/s)
        printf "| %s | %s | %.1f | %.1f | %.2f | %.2f (%.0f%%) | %.2f (%.0f%%) | %.2f (%.0f%%) | %.2f (%.0f%%) | %.0f |\n",
          env, method, fwd, bwd, mb, tl, 100 * lf / tl, tb, 100 * lb / tb, ta, 100 * la / ta,
          tl + tb + ta, 100 * (lf + lb + la) / (tl + tb + ta), sps
      }'
  done
done
