#!/usr/bin/env bash
# pigoal's DQN on Object Manipulation `small` (layout seed 1, a tuning layout), trained on the
# native world and on the same world exported to a file (`pigoal env export`, the file the
# PyTorch reference reads), seeds 100-102, 20,000 steps, greedy success over 200 episodes every
# 2,000 steps. One line per side and seed: the ten evaluations.
#
#   results/reference-gap/run.sh BIN [WORK]
set -euo pipefail
BIN=$(realpath "$1") work=${2:-$(mktemp -d)}
mkdir -p "$work" && cd "$work"
$BIN env export --env object-manipulation --preset small --layout-seed 1 --out mdp.npz > /dev/null
for seed in 100 101 102; do
  for side in native file; do
    if [ $side = native ]; then envflags="--env object-manipulation --preset small --layout-seed 1"; else envflags="--env file:mdp.npz"; fi
    rm -rf $side-$seed
    RAYON_NUM_THREADS=1 nice $BIN train $envflags --method dqn --seed $seed --steps 20000 --eval-interval 2000 --log-interval 2000 --eval-episodes 200 --checkpoint-interval 1000000000 --out $side-$seed > $side-$seed.log 2>&1
    echo "$side $seed $(awk -F, 'NR>1 && $4!="" {printf "%s ", $4}' $side-$seed/metrics.csv)"
  done
done
