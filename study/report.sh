#!/usr/bin/env bash
# The generated half of study/RESULTS.md: `pigoal report` over the study's committed runs, into
# study/report/ (one folder per table or figure, each a report.md with its figures), and the
# machine time the runs took (machine-hours.md, by study/machine_hours.py) and the random policy's
# success in the extras' worlds (random-policy.md, by study/random_policy.py). The written
# analysis in RESULTS.md reads these. It reads only finished runs, the ones study/add-finished.sh
# commits, so that a clean clone makes the same report while the study is still running here:
# a view of each sweep under a temporary folder holds its manifest's rows of its finished runs
# and links to them, and a sweep with none yet is left out. Each report.md counts the runs it read.
#
#   study/report.sh
#
# PIGOAL is the current build (the pinned study build predates the multi-sweep report); it reads
# the same files, and each report names the commit its runs were built from.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
PIGOAL=$(realpath "${PIGOAL:-target/release/pigoal}")
ENVS=(object-manipulation object-search embodied-qa)
PAPER_ORDER=(pi-goal ib vae rad curl dqn)   # the paper's Table I columns
VARIANTS=(pi-goal-shared pi-goal-mean pi-goal-no-infomin pi-goal-no-infomax)

view=$(mktemp -d)
trap 'rm -rf "$view"' EXIT
rm -rf study/report   # all of it is made again below, so no report outlives its sweeps

# The sweeps among SWEEP… that have a finished run, each made in $view with only those runs.
existing() {
  for sweep in "$@"; do
    [ -f "$sweep/manifest.tsv" ] || continue
    local finished=()
    mapfile -t finished < <(grep -l '"state": *"finished"' "$sweep"/runs/*/status.json 2>/dev/null)
    [ ${#finished[@]} -gt 0 ] || continue
    mkdir -p "$view/$sweep/runs"
    for status in "${finished[@]}"; do
      ln -sfn "$PWD/$(dirname "$status")" "$view/$sweep/runs/"
    done
    # The manifest's header and the rows of the finished runs (column 2 names the run).
    awk -F'\t' -v runs="$view/$sweep/runs" 'NR == 1 || system("test -e \"" runs "/" $2 "\"") == 0' \
      "$sweep/manifest.tsv" > "$view/$sweep/manifest.tsv"
    echo "$sweep"
  done
  true
}

report() { # NAME SWEEPS… -- FLAGS…
  local name=$1 sweeps=()
  shift
  while [ "$1" != -- ]; do sweeps+=("$1"); shift; done
  shift
  [ ${#sweeps[@]} -gt 0 ] || return 0
  (cd "$view" && "$PIGOAL" report "${sweeps[@]}" --out "$root/study/report/$name" "$@")
}

# Table I: every benchmark's six methods, in the paper's order, at B1 and B2 beside the paper's
# 1M and 5M; with the ε-greedy training success (the paper's "training performance") beside it.
table1=()
for env in "${ENVS[@]}"; do
  mapfile -t sweeps < <(for method in "${PAPER_ORDER[@]}"; do existing "study/table1/$env-$method"; done)
  table1+=("${sweeps[@]}")
  # One benchmark alone, as the plan's statistics ask: its own IQMs and P(PI-Goal > X).
  report "table1-$env" "${sweeps[@]}" -- --fractions 2/3,1
done
report table1 "${table1[@]}" -- --fractions 2/3,1 --paper 1M,5M --format md,csv,latex
report table1-train "${table1[@]}" -- --fractions 2/3,1 --metric train

# Figs. 3b, 5 and 6 on the two benchmarks of the figures stage, each with Table I's PI-Goal runs
# (seeds 0–9 at the tuned β) beside the figure's own sweeps; Fig. 5 also takes the no-infomin
# variant's runs as β = 0 (PLAN.md, "Tier 2"). Fig. 6 reads the ε-greedy training
# success, as the paper's Fig. 6 ("training performance") does, with the greedy success beside it.
# Each comes twice: over every seed the figure's sweeps have, seeds 3-9 (study/run.sh
# figures-seeds-3-9) among them; and as the plan first read it, seeds 0-2 alone (-seeds-0-2).
tier2() { # SWEEP: its runs at the seeds $suffix reads, under $figures
  existing "$figures/$1"
  if [ -z "$suffix" ]; then existing "$figures/$1-seeds-3-9"; fi
}
figure_reports() { # NAME_PREFIX FIGURES_FOLDER TABLE1_FOLDER
  local prefix=$1 figures=$2 table1=$3 suffix env
  for suffix in "" -seeds-0-2; do
    for env in object-manipulation embodied-qa; do
      mapfile -t variants < <(for v in "${VARIANTS[@]}"; do tier2 "$env-$v"; done)
      mapfile -t betas < <(tier2 "$env-pi-goal-beta")
      mapfile -t shared < <(tier2 "$env-pi-goal-shared")
      mapfile -t no_infomin < <(tier2 "$env-pi-goal-no-infomin")   # Fig. 5's β = 0
      mapfile -t pi_goal < <(existing "$table1/$env-pi-goal")
      if [ ${#shared[@]} -gt 0 ]; then report "${prefix}fig3b-$env$suffix" "${pi_goal[@]}" "${shared[@]}" -- --fractions 2/3,1; fi
      if [ ${#betas[@]} -gt 0 ]; then
        # P against the tuned β (Table I's pi-goal) and against the paper's best, β = 0.01.
        report "${prefix}fig5-$env$suffix" "${pi_goal[@]}" "${betas[@]}" "${no_infomin[@]}" -- --fractions 2/3,1 \
          --reference "pi-goal,pi-goal beta=0.01"
      fi
      if [ ${#variants[@]} -gt 0 ]; then
        report "${prefix}fig6-$env$suffix" "${pi_goal[@]}" "${variants[@]}" -- --metric train
        report "${prefix}fig6-$env-greedy$suffix" "${pi_goal[@]}" "${variants[@]}" -- --fractions 2/3,1   # Table I's metric
      fi
    done
  done
}
figure_reports "" study/figures study/table1
for env in object-manipulation embodied-qa; do   # Fig. 5 seed pair by seed pair, both readings
  if [ -d "study/report/fig5-$env-seeds-0-2" ]; then
    python3 study/fig5_pairs.py "$env" > "study/report/fig5-$env-seeds-0-2/pairs.md"
  fi
  if [ -d "study/report/fig5-$env" ]; then
    python3 study/fig5_pairs.py "$env" --seeds 0-9 > "study/report/fig5-$env/pairs.md"
  fi
done
# Tier 3, the extras: PI-Goal, DQN and the best other method of Table I (study/tuned.tsv's
# best-baseline row) at one goal count a report (Table I holds 24 goals and 16 questions), and
# on the held-out goals, in greedy success on the held-out and on the training goals; each also
# in ε-greedy training success (-train).
best=$(awk -F'\t' '$1 == "best-baseline" {print $2}' study/tuned.tsv)
for extra in om-goals96 om-goals384 eqa-goals8 eqa-goals32 om-heldout eqa-heldout; do
  mapfile -t sweeps < <(for method in pi-goal dqn $best; do existing "study/extras/$extra-$method"; done)
  report "extras-$extra" "${sweeps[@]}" -- --fractions 2/3,1
  report "extras-$extra-train" "${sweeps[@]}" -- --fractions 2/3,1 --metric train   # the plan's second metric
  if [[ $extra == *heldout ]]; then report "extras-$extra-held-out" "${sweeps[@]}" -- --fractions 2/3,1 --metric held-out; fi
done
python3 study/extras_pairs.py > study/report/extras-seeds-0-2.md   # the plan's seeds, every count
python3 study/random_policy.py "$PIGOAL" > study/report/random-policy.md   # the floor they read against
# The second edition (PLAN.md, Part 2) into study/report/second/: Table I with a seventh arm,
# `pi-goal-joint`, the first edition's joint update, on the same seeds as Algorithm 1's PI-Goal.
SECOND_ORDER=(pi-goal pi-goal-joint ib vae rad curl dqn)
table1=()
for env in "${ENVS[@]}"; do
  mapfile -t sweeps < <(for method in "${SECOND_ORDER[@]}"; do existing "study/second/table1/$env-$method"; done)
  table1+=("${sweeps[@]}")
  report "second/table1-$env" "${sweeps[@]}" -- --fractions 2/3,1
done
report second/table1 "${table1[@]}" -- --fractions 2/3,1 --paper 1M,5M --format md,csv,latex
report second/table1-train "${table1[@]}" -- --fractions 2/3,1 --metric train
# ψ pre-training (Part 2, item 3): the pre-trained runs beside Table I's PI-Goal on the same seeds,
# P(pre-trained > not) as the probability of improvement.
for env in object-manipulation embodied-qa; do
  mapfile -t pretrained < <(existing "study/second/pretrain/$env-pi-goal")
  mapfile -t pi_goal < <(existing "study/second/table1/$env-pi-goal")
  if [ ${#pretrained[@]} -gt 0 ]; then
    report "second/pretrain-$env" "${pi_goal[@]}" "${pretrained[@]}" -- --fractions 2/3,1 \
      --reference "pi-goal pretrain_steps=5000"
  fi
done
# Goals per goal state (Part 2, item 2): each setting's four arms in a report of its own (the
# runs of one arm share their names across settings), and the trend over the settings, Table I's
# one goal per goal state first (goals-trend.md, by study/goals_trend.py).
best=$(awk -F'\t' '$1 == "best-baseline" {print $2}' study/second/tuned.tsv)
for setting in om-goals96 om-goals384 os-goals24 os-goals48; do
  mapfile -t sweeps < <(for method in pi-goal dqn rad $best; do existing "study/second/goals/$setting-$method"; done)
  report "second/goals-$setting" "${sweeps[@]}" -- --fractions 2/3,1
done
if [ -d study/report/second ]; then python3 study/goals_trend.py > study/report/second/goals-trend.md; fi
# Figs. 3b, 5 and 6 with Algorithm 1's schedule (Part 2, item 4), beside the second edition's
# Table I PI-Goal, as the first edition's above.
figure_reports second/ study/second/figures study/second/table1
# Exploratory, not in PLAN.md (read after Fig. 3b): the shared-encoder variant at every seed beside
# Table I's baselines, P(pi-goal-shared > X). Untuned beyond PI-Goal's setting; no Object Search.
for env in object-manipulation embodied-qa; do
  mapfile -t shared < <(existing "study/second/figures/$env-pi-goal-shared" "study/second/figures/$env-pi-goal-shared-seeds-3-9")
  mapfile -t baselines < <(for method in pi-goal ib vae rad curl dqn; do existing "study/second/table1/$env-$method"; done)
  if [ ${#shared[@]} -gt 0 ]; then
    report "second/shared-vs-baselines-$env" "${baselines[@]}" "${shared[@]}" -- --fractions 2/3,1 --reference pi-goal-shared
  fi
done
for env in object-manipulation embodied-qa; do   # Fig. 5 seed pair by seed pair, as above
  for seeds in 0-2 0-9; do
    folder=study/report/second/fig5-$env
    if [ $seeds = 0-2 ]; then folder=$folder-seeds-0-2; fi
    if [ -d "$folder" ]; then python3 study/fig5_pairs.py "$env" --seeds $seeds --edition second > "$folder/pairs.md"; fi
  done
done
# The machine time the finished runs took, beside PLAN.md's estimate.
python3 study/machine_hours.py > study/report/machine-hours.md
echo "study/report/ holds: $(ls study/report | paste -sd' '); study/report/second/: $(ls study/report/second 2>/dev/null | paste -sd' ')"
