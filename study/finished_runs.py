"""What the study's Python scripts read from its committed runs: whether a run finished, its
greedy success at an evaluation and its ε-greedy training success, the tuned settings in
study/tuned.tsv, and the share of seed pairs in which one arm beats another.

Three seeds a side make rliable's bootstrap interval meaningless, so the scripts that read the
plan's 3-seed tiers at seeds 0-2 (fig5_pairs.py, extras_pairs.py) report the pairwise share
alone. The intervals, where the study reads them, come from `pigoal report`.
"""

import csv
import json
import statistics

# Each benchmark's study budget B1 in environment steps (PLAN.md); B2 is 1.5 × B1 (amendment).
B1 = {"object-manipulation": 20000, "embodied-qa": 40000}
SEEDS = range(3)


def budgets(env):
    """B1 and B2 of `env`, in environment steps."""
    return B1[env], B1[env] * 3 // 2


def finished(run):
    status = run / "status.json"
    return status.exists() and json.loads(status.read_text()).get("state") == "finished"


def success(run, step, pool="train"):
    """The run's greedy success on `pool` ("train" or "held-out") at `step`, or None before it
    gets there."""
    for line in (run / "evaluations.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row["env_steps"] == step and row["pool"] == pool:
            return row["successes"] / row["episodes"]
    return None


def train_success(run, step):
    """The run's ε-greedy training success (its last 100 training episodes, the paper's "training
    performance") at `step`, or None before it gets there."""
    with open(run / "metrics.csv", newline="") as metrics:
        for row in csv.DictReader(metrics):
            if int(row["env_steps"]) == step and row["train_success_rate"]:
                return float(row["train_success_rate"])
    return None


def seed_runs(sweep, name, seeds=SEEDS):
    """The finished runs named `name`-sSEED in `sweep`, at `seeds` (the plan's 0-2 unless told)."""
    folder = sweep / "runs"
    return [folder / f"{name}-s{seed}" for seed in seeds if finished(folder / f"{name}-s{seed}")]


def improvement(xs, ys):
    """P(X > Y) over all pairs, ties counting half."""
    return sum((x > y) + 0.5 * (x == y) for x in xs for y in ys) / (len(xs) * len(ys))


def mean_sd(values):
    """"mean ± sd" to three decimals, the mean alone for one value, "–" for none."""
    if not values:
        return "–"
    if len(values) == 1:
        return f"{values[0]:.3f}"
    return f"{statistics.mean(values):.3f} ± {statistics.stdev(values):.3f}"


def tuned_row(study, name):
    """The text after the tab on study/tuned.tsv's row `name`."""
    for line in (study / "tuned.tsv").read_text().splitlines():
        row, _, settings = line.partition("\t")
        if row == name:
            return settings
    raise SystemExit(f"study/tuned.tsv has no {name} row")


def tuned(study, method):
    """`method`'s tuned setting in study/tuned.tsv, as a setting → value mapping."""
    return dict(kv.split("=") for kv in tuned_row(study, method).split())


def best_baseline(study):
    """Table I's best other method, which study/tuned.tsv's best-baseline row names."""
    return tuned_row(study, "best-baseline")
