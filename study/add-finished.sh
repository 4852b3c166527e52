#!/usr/bin/env bash
# Stages for commit what the study keeps of its finished runs (PLAN.md, "Machine-hours"): each
# sweep's manifest.tsv, and each finished run's config.toml, provenance.json, metrics.csv,
# evaluations.jsonl and status.json, and pretrain.json where the run pre-trained ψ. Runs still
# going are left out (a new machine starts them again); checkpoints, locks and train.log never go
# in (.gitignore).
set -euo pipefail
cd "$(dirname "$0")/.."
added=0
for manifest in $(find study -name manifest.tsv -not -path 'study/bin/*' | sort); do
  sweep=$(dirname "$manifest")
  git add "$manifest"
  for status in "$sweep"/runs/*/status.json; do
    [ -f "$status" ] || continue
    grep -q '"state": *"finished"' "$status" || continue
    run=$(dirname "$status")
    git add "$run"/{config.toml,provenance.json,metrics.csv,evaluations.jsonl,status.json}
    [ -f "$run/pretrain.json" ] && git add "$run/pretrain.json"
    added=$((added + 1))
  done
done
echo "staged $added finished runs"
