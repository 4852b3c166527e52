#!/usr/bin/env bash
# The reproduction study's sweeps (study/PLAN.md), in the plan's order, one `pigoal sweep` per
# benchmark and method. Every sweep resumes where it stopped and skips its finished runs, so
# running a stage again continues it.
#
#   study/run.sh STAGE [--dry-run]      STAGE: tune | table1 | figures | extras
#
# PIGOAL is the study's pinned build (study/build.sh makes it); the runs' provenance.json
# records its commit.
set -euo pipefail
cd "$(dirname "$0")/.."
PIGOAL=${PIGOAL:-study/bin/pigoal}
STAGE=${1:?usage: study/run.sh tune|table1|figures|extras [--dry-run]}
shift
EXTRA=("$@")

# Budgets (PLAN.md, "Benchmarks and budgets"): B1, B2 = 1.5 × B1, an evaluation every B1 / 10.
b1() { case $1 in object-manipulation) echo 20000 ;; *) echo 40000 ;; esac; }
b2() { echo $(($(b1 "$1") * 3 / 2)); }
schedule() { echo "--set eval_interval=$(($(b1 "$1") / 10)) --set log_interval=1000"; }

# Each method's own coefficient in tuning (PLAN.md, "Tuning").
coefficient() {
  case $1 in
    dqn | rad) echo "target_update_interval=500,2000" ;;
    pi-goal) echo "beta=0.001,0.01" ;;
    ib) echo "ib_beta=0.000003,0.00003" ;;
    vae) echo "vae_beta=0.1,1" ;;
    curl) echo "curl_momentum=0.01,0.05" ;;
  esac
}

sweep() { # OUT ENV STEPS ARGS…
  local out=$1 env=$2 steps=$3
  shift 3
  # shellcheck disable=SC2046
  "$PIGOAL" sweep --envs "$env" --presets small --steps "$steps" $(schedule "$env") "$@" \
    --out "study/$out" "${EXTRA[@]}"
}

METHODS=(dqn vae rad curl ib pi-goal)
case $STAGE in
  tune)
    for method in "${METHODS[@]}"; do
      for env in object-manipulation object-search; do
        sweep "tuning/$env-$method" "$env" "$(b1 $env)" --methods "$method" --seeds 100 \
          --set layout_seed=1 --grid learning_rate=0.0001,0.0003 --grid "$(coefficient $method)"
      done
    done
    ;;
  table1 | figures | extras)
    echo "stage $STAGE: its settings come from the tuning (PLAN.md, \"Tuning\"), not yet chosen" >&2
    exit 2
    ;;
  *)
    echo "unknown stage '$STAGE' (accepted: tune, table1, figures, extras)" >&2
    exit 2
    ;;
esac
