"""Fig. 5 at the plan's seeds: each β's greedy success at B1 and B2 over seeds 0-2, and the share of
seed pairs in which one β's run beats another's (rliable's probability of improvement without its
interval, which three seeds a side would not make meaningful), from the finished runs' committed
evaluations.jsonl. PLAN.md, "Tier 2": β = 0 is `pi-goal-no-infomin`, and the tuned β is Table I's
PI-Goal at seeds 0-2. `pigoal report` sets all ten of Table I's seeds beside the sweep instead.
Printed as Markdown.

    python3 study/fig5_pairs.py ENV        ENV: object-manipulation | embodied-qa
"""

import json
import statistics
import sys
from pathlib import Path

STUDY = Path(__file__).parent
B1 = {"object-manipulation": 20000, "embodied-qa": 40000}
SEEDS = range(3)


def success(run, step):
    """The run's greedy success on the training goals at `step`, or None before it gets there."""
    for line in (run / "evaluations.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row["env_steps"] == step and row["pool"] == "train":
            return row["successes"] / row["episodes"]
    return None


def finished(run):
    status = run / "status.json"
    return status.exists() and json.loads(status.read_text()).get("state") == "finished"


def arms(study, env, tuned_beta):
    """β (as written) → its runs at seeds 0-2, finished ones only."""
    def runs(sweep, name):
        folder = study / sweep / "runs"
        return [folder / f"{name}-s{seed}" for seed in SEEDS if finished(folder / f"{name}-s{seed}")]

    found = {"0": runs(f"figures/{env}-pi-goal-no-infomin", f"{env}-small-pi-goal-no-infomin")}
    for beta in ("0.0001", "0.001", "0.01", "0.1", "1"):
        if beta == tuned_beta:
            found[beta] = runs(f"table1/{env}-pi-goal", f"{env}-small-pi-goal")
        else:
            found[beta] = runs(f"figures/{env}-pi-goal-beta", f"{env}-small-pi-goal-beta={beta}")
    return {beta: found[beta] for beta in sorted(found, key=float) if found[beta]}


def improvement(xs, ys):
    """P(X > Y) over all pairs, ties counting half."""
    return sum((x > y) + 0.5 * (x == y) for x in xs for y in ys) / (len(xs) * len(ys))


def tuned_beta(study):
    for line in (study / "tuned.tsv").read_text().splitlines():
        method, _, settings = line.partition("\t")
        if method == "pi-goal":
            return dict(kv.split("=") for kv in settings.split())["beta"]
    raise SystemExit("study/tuned.tsv has no pi-goal row")


def main():
    env = sys.argv[1] if len(sys.argv) > 1 else ""
    if env not in B1:
        print(f"unknown benchmark '{env}' (accepted: {', '.join(B1)})", file=sys.stderr)
        sys.exit(2)
    steps = (B1[env], B1[env] * 3 // 2)
    tuned = tuned_beta(STUDY)
    scores = {
        beta: [[success(run, step) for run in runs] for step in steps]
        for beta, runs in arms(STUDY, env, tuned).items()
    }
    print(f"Greedy success over seeds 0-2 (β = {tuned} is Table I's PI-Goal; β = 0 is pi-goal-no-infomin):\n")
    print("| β | seeds | at B1 | at B2 |")
    print("|---|---|---|---|")
    for beta, (at_b1, at_b2) in scores.items():
        cells = [f"{statistics.mean(v):.3f} ± {statistics.stdev(v):.3f}" if len(v) > 1 else f"{v[0]:.3f}" for v in (at_b1, at_b2)]
        print(f"| {beta} | {len(at_b1)} | {cells[0]} | {cells[1]} |")
    for index, name in enumerate(("B1", "B2")):
        print(f"\nP(row's β beats column's β) at {name}, over pairs of seeds:\n")
        print("| β | " + " | ".join(scores) + " |")
        print("|---" * (len(scores) + 1) + "|")
        for row, row_scores in scores.items():
            cells = [f"{improvement(row_scores[index], column[index]):.2f}" for column in scores.values()]
            print(f"| {row} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
