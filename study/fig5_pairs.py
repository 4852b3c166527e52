"""Fig. 5 seed pair by seed pair: each β's greedy success at B1 and B2, and the share of seed pairs
in which one β's run beats another's (rliable's probability of improvement), from the finished
runs' committed evaluations.jsonl. PLAN.md, "Tier 2": β = 0 is `pi-goal-no-infomin`, and the tuned
β is Table I's PI-Goal. By default it reads the plan's seeds 0-2, where the share stands without an
interval, which three seeds a side would not make meaningful. `--seeds 0-9` reads Tier 2's seeds
3-9 too (the amendment of 2026-12-21). P(β = 0.01 > X), the paper's best against each other β,
with its 95% stratified-bootstrap interval, is in the Fig. 5 report itself (study/report.sh asks
`pigoal report` for it with --reference). Printed as Markdown.

    python3 study/fig5_pairs.py ENV [--seeds 0-2|0-9] [--edition first|second]
        ENV: object-manipulation | embodied-qa; --edition second reads study/second/ (PLAN.md, Part 2)
"""

import sys
from pathlib import Path

from finished_runs import B1, SEEDS, budgets, improvement, mean_sd, seed_runs, success, tuned

STUDY = Path(__file__).parent
# What --seeds accepts: the plan's first reading, and every Tier 2 seed.
READINGS = {"0-2": SEEDS, "0-9": range(10)}
# What --edition accepts: each edition's folder, which holds its tuned.tsv, table1/ and figures/.
EDITIONS = {"first": STUDY, "second": STUDY / "second"}


def arms(study, env, tuned_beta, seeds=SEEDS):
    """β (as written) → its finished runs at `seeds`. Seeds 3-9 of the figures' sweeps are in
    their own `-seeds-3-9` folders; Table I's PI-Goal holds all ten."""
    def runs(sweep, name):
        folders = [study / sweep, study / f"{sweep}-seeds-3-9"] if sweep.startswith("figures/") else [study / sweep]
        return [run for folder in folders for run in seed_runs(folder, name, seeds)]

    found = {"0": runs(f"figures/{env}-pi-goal-no-infomin", f"{env}-small-pi-goal-no-infomin")}
    for beta in ("0.0001", "0.001", "0.01", "0.1", "1"):
        if beta == tuned_beta:
            found[beta] = runs(f"table1/{env}-pi-goal", f"{env}-small-pi-goal")
        else:
            found[beta] = runs(f"figures/{env}-pi-goal-beta", f"{env}-small-pi-goal-beta={beta}")
    return {beta: found[beta] for beta in sorted(found, key=float) if found[beta]}


def arguments(argv):
    """(ENV, the --seeds reading, the --edition); ValueError names what is wrong and what is
    accepted."""
    env = argv[0] if argv else ""
    if env not in B1:
        raise ValueError(f"unknown benchmark '{env}' (accepted: {', '.join(B1)})")
    options = {"--seeds": ("0-2", READINGS), "--edition": ("first", EDITIONS)}
    chosen = {flag: default for flag, (default, _) in options.items()}
    rest = argv[1:]
    while rest:
        flag = rest[0]
        if flag not in options or len(rest) < 2:
            raise ValueError(
                f"'{' '.join(rest)}' is not understood (accepted: --seeds 0-2|0-9, --edition first|second)"
            )
        accepted = options[flag][1]
        if rest[1] not in accepted:
            raise ValueError(f"{flag} '{rest[1]}' is not accepted (accepted: {', '.join(accepted)})")
        chosen[flag] = rest[1]
        rest = rest[2:]
    return env, chosen["--seeds"], chosen["--edition"]


def main():
    try:
        env, reading, edition = arguments(sys.argv[1:])
    except ValueError as error:
        print(error, file=sys.stderr)
        sys.exit(2)
    steps = budgets(env)
    study = EDITIONS[edition]
    tuned_beta = tuned(study, "pi-goal")["beta"]
    scores = {
        beta: [[success(run, step) for run in runs] for step in steps]
        for beta, runs in arms(study, env, tuned_beta, READINGS[reading]).items()
    }
    print(f"Greedy success over seeds {reading} (β = {tuned_beta} is Table I's PI-Goal; β = 0 is pi-goal-no-infomin):\n")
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
