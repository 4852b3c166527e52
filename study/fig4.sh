#!/usr/bin/env bash
# Fig. 4 (PLAN.md, "The grid"): the PCA of φ(g) of PI-Goal and of DQN's goal encoder, from seed
# 0's final checkpoint of the Table I run on ENV, into study/figures/fig4/: each figure as PNG
# and SVG, and beside it a .txt with what `pigoal viz goals` said, the groups' silhouette in φ's
# means included (how well goals with close goal states cluster, the figure's claim in a number).
#
#   study/fig4.sh ENV        ENV: object-manipulation | embodied-qa
#
# Checkpoints are not committed. Where this machine still holds the run's final checkpoint it is
# used; otherwise the run is trained again with the pinned build from its committed config.toml
# (same seed, same results: PLAN.md, "The build") into target/fig4/, and the figure is made only
# if the new run's metrics.csv (less its speed column) and evaluations.jsonl equal the committed
# ones.
set -euo pipefail
cd "$(dirname "$0")/.."
PIGOAL=${PIGOAL:-study/bin/pigoal}
# The drawing reads the checkpoint and changes no numerics: the current build, which draws only
# the means of a method that does not train σ of φ(g) (DQN), where the pinned build drew samples
# of its untrained σ.
VIZ=${VIZ:-target/release/pigoal}
ENV=${1:?usage: study/fig4.sh object-manipulation|embodied-qa}
out=study/figures/fig4
mkdir -p "$out"

without_speed() { # metrics.csv less its sps column, whose wall-clock figures differ run to run
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "sps") s = i }
           { line = ""; for (i = 1; i <= NF; i++) if (i != s) line = line (line == "" ? "" : ",") $i; print line }' "$1"
}

for method in pi-goal dqn; do
  run=study/table1/$ENV-$method/runs/$ENV-small-$method-s0
  if ! grep -q '"state": *"finished"' "$run/status.json" 2>/dev/null; then
    echo "$run has not finished: run study/run.sh table1 first" >&2
    exit 2
  fi
  if ! ls "$run"/checkpoints/*.safetensors > /dev/null 2>&1; then
    again=target/fig4/$ENV-$method-s0
    if ! grep -q '"state": *"finished"' "$again/status.json" 2>/dev/null; then
      rm -rf "$again"
      echo "training $run again into $again (its checkpoints are not on this machine)"
      "$PIGOAL" train --config "$run/config.toml" --out "$again" > /dev/null
    fi
    if ! cmp -s <(without_speed "$run/metrics.csv") <(without_speed "$again/metrics.csv") \
      || ! cmp -s "$run/evaluations.jsonl" "$again/evaluations.jsonl"; then
      echo "$again does not repeat $run: not the same build or not deterministic; no figure made" >&2
      exit 1
    fi
    echo "$again repeats $run: metrics and evaluations equal"
    run=$again
  fi
  "$VIZ" viz goals --run "$run" --out "$out/$ENV-$method-s0.png" | tee "$out/$ENV-$method-s0.txt"
done
