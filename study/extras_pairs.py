"""The extras (PLAN.md, "Tier 3") at the plan's seeds 0-2: PI-Goal, DQN and Table I's best other
method, in greedy success at B1 and B2 against the number of goals (with the ε-greedy training
success at B2 beside it, the plan's second metric), and on held-out goals. The
middle goal count of each benchmark (24 goals, 16 questions) is Table I's runs at seeds 0-2, so
every count has the same seeds. P(PI-Goal > X) is the share of seed pairs in which PI-Goal's run
beats X's, as in fig5_pairs.py. The paper's explanation, goals that share goal states, predicts
that PI-Goal's lead over DQN grows with the count. Printed as Markdown.

    python3 study/extras_pairs.py
"""

from pathlib import Path

from finished_runs import SEEDS, best_baseline, budgets, improvement, mean_sd, seed_runs, success, train_success

STUDY = Path(__file__).parent
# Each benchmark's short name in the extras' sweeps, and its goal counts: (count, sweep stem),
# the stem None for Table I's count.
GOAL_COUNTS = {
    "object-manipulation": ("om", [(24, None), (96, "goals96"), (384, "goals384")]),
    "embodied-qa": ("eqa", [(8, "goals8"), (16, None), (32, "goals32")]),
}
BENCHMARK_NAMES = {"object-manipulation": "Object Manipulation", "embodied-qa": "Embodied QA"}
METHOD_NAMES = {"pi-goal": "PI-Goal", "dqn": "DQN", "rad": "RAD", "curl": "CURL", "vae": "VAE", "ib": "IB"}


def runs(study, env, stem, method):
    """The finished seed 0-2 runs of `method` in the extras' sweep `stem` ("goals96",
    "heldout", ...) on `env`, or in Table I's sweep when `stem` is None."""
    if stem is None:
        sweep = study / "table1" / f"{env}-{method}"
    else:
        sweep = study / "extras" / f"{GOAL_COUNTS[env][0]}-{stem}-{method}"
    return seed_runs(sweep, f"{env}-small-{method}")


def scores(found, step, read=success):
    """Each run's `read(run, step)` (its greedy success on the training goals unless told),
    leaving out runs that never got there."""
    return [score for score in (read(run, step) for run in found) if score is not None]


def held_out_success(run, step):
    """The run's greedy success on the goals never commanded in training."""
    return success(run, step, "held-out")


def cell(values):
    """mean ± sd, with the number of seeds when it is short of the plan's three."""
    short = f" ({len(values)} seed{'s' if len(values) > 1 else ''})" if 0 < len(values) < len(SEEDS) else ""
    return mean_sd(values) + short


def pairs(ours, theirs):
    """P(ours > theirs) over seed pairs, two decimals, or a dash while either has no run."""
    return f"{improvement(ours, theirs):.2f}" if ours and theirs else "–"


def goal_count_table(study, methods, what, budget, read):
    """`what` at `budget` ("B1" or "B2") against the number of goals, each run's figure
    `read(run, step)`."""
    names = [METHOD_NAMES[m] for m in methods]
    rivals = methods[1:]
    index = ("B1", "B2").index(budget)
    print(f"\n{what} at {budget} against the number of goals (seeds 0-2):\n")
    header = ["benchmark", "goals", *names, *(f"P(PI-Goal > {METHOD_NAMES[r]})" for r in rivals)]
    print("| " + " | ".join(header) + " |")
    print("|---" * len(header) + "|")
    for env, (_, counts) in GOAL_COUNTS.items():
        step = budgets(env)[index]
        for count, stem in counts:
            arm = {m: scores(runs(study, env, stem, m), step, read) for m in methods}
            cells = [cell(arm[m]) for m in methods] + [pairs(arm[methods[0]], arm[r]) for r in rivals]
            print(f"| {BENCHMARK_NAMES[env]} | {count} | " + " | ".join(cells) + " |")


def held_out_table(study, methods):
    ours = methods[0]
    print("\nHeld-out goals at B2 (seeds 0-2): greedy success on the goals never commanded in training,")
    print("beside the success on the training goals, and P(PI-Goal > X) on each:\n")
    header = ["benchmark", "method", "held-out goals", "training goals", "P(PI-Goal > X), held-out", "P(PI-Goal > X), training"]
    print("| " + " | ".join(header) + " |")
    print("|---" * len(header) + "|")
    for env in GOAL_COUNTS:
        step = budgets(env)[1]
        found = {m: runs(study, env, "heldout", m) for m in methods}
        held = {m: scores(found[m], step, held_out_success) for m in methods}
        train = {m: scores(found[m], step) for m in methods}
        for method in methods:
            versus = ["", ""] if method == ours else [pairs(held[ours], held[method]), pairs(train[ours], train[method])]
            cells = [BENCHMARK_NAMES[env], METHOD_NAMES[method], cell(held[method]), cell(train[method]), *versus]
            print("| " + " | ".join(cells) + " |")


def main():
    methods = ["pi-goal", "dqn", best_baseline(STUDY)]
    print(f"The extras read at seeds 0-2; {METHOD_NAMES[methods[2]]} is Table I's best other method (study/tuned.tsv).")
    print("A dash is an arm with no finished run yet.")
    goal_count_table(STUDY, methods, "Greedy success", "B1", success)
    goal_count_table(STUDY, methods, "Greedy success", "B2", success)
    goal_count_table(STUDY, methods, "ε-greedy training success", "B2", train_success)
    held_out_table(STUDY, methods)


if __name__ == "__main__":
    main()
