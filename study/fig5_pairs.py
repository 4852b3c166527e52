"""Fig. 5 at the plan's seeds: each β's greedy success at B1 and B2 over seeds 0-2, and the share of
seed pairs in which one β's run beats another's (rliable's probability of improvement without its
interval, which three seeds a side would not make meaningful), from the finished runs' committed
evaluations.jsonl. PLAN.md, "Tier 2": β = 0 is `pi-goal-no-infomin`, and the tuned β is Table I's
PI-Goal at seeds 0-2. `pigoal report` sets all ten of Table I's seeds beside the sweep instead.
Printed as Markdown.

    python3 study/fig5_pairs.py ENV        ENV: object-manipulation | embodied-qa
"""

import sys
from pathlib import Path

from finished_runs import B1, budgets, improvement, mean_sd, seed_runs, success, tuned

STUDY = Path(__file__).parent


def arms(study, env, tuned_beta):
    """β (as written) → its runs at seeds 0-2, finished ones only."""
    def runs(sweep, name):
        return seed_runs(study / sweep, name)

    found = {"0": runs(f"figures/{env}-pi-goal-no-infomin", f"{env}-small-pi-goal-no-infomin")}
    for beta in ("0.0001", "0.001", "0.01", "0.1", "1"):
        if beta == tuned_beta:
            found[beta] = runs(f"table1/{env}-pi-goal", f"{env}-small-pi-goal")
        else:
            found[beta] = runs(f"figures/{env}-pi-goal-beta", f"{env}-small-pi-goal-beta={beta}")
    return {beta: found[beta] for beta in sorted(found, key=float) if found[beta]}


def main():
    env = sys.argv[1] if len(sys.argv) > 1 else ""
    if env not in B1:
        print(f"unknown benchmark '{env}' (accepted: {', '.join(B1)})", file=sys.stderr)
        sys.exit(2)
    steps = budgets(env)
    tuned_beta = tuned(STUDY, "pi-goal")["beta"]
    scores = {
        beta: [[success(run, step) for run in runs] for step in steps]
        for beta, runs in arms(STUDY, env, tuned_beta).items()
    }
    print(f"Greedy success over seeds 0-2 (β = {tuned_beta} is Table I's PI-Goal; β = 0 is pi-goal-no-infomin):\n")
    print("| β | seeds | at B1 | at B2 |")
    print("|---|---|---|---|")
    for beta, (at_b1, at_b2) in scores.items():
        print(f"| {beta} | {len(at_b1)} | {mean_sd(at_b1)} | {mean_sd(at_b2)} |")
    for index, name in enumerate(("B1", "B2")):
        print(f"\nP(row's β beats column's β) at {name}, over pairs of seeds:\n")
        print("| β | " + " | ".join(scores) + " |")
        print("|---" * (len(scores) + 1) + "|")
        for row, row_scores in scores.items():
            cells = [f"{improvement(row_scores[index], column[index]):.2f}" for column in scores.values()]
            print(f"| {row} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
