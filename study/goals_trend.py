"""The second edition's goals per goal state (PLAN.md, Part 2, "The grid", item 2): PI-Goal, DQN,
RAD and Table I's best other arm on Object Manipulation `small` with 1, 4 and 16 goal images per
pose (24, 96 and 384 goals on 24 poses) and Object Search `small` with 1, 4 and 8 wordings per
product (6, 24 and 48 goals on 6 products), seeds 0-9. One goal per goal state is Table I's runs.
The plan reads its claim as P(PI-Goal > DQN) rising with the goals per goal state, on each
benchmark; this prints, per benchmark and setting, each arm's greedy success (mean ± sd) at B1
and B2 and P(PI-Goal > X) with its 95% bootstrap interval (one task: each arm's runs resampled
with replacement, 10,000 replicates, seeded by the cell, so that a cell's interval does not move
as other cells fill in), as rliable computes both for one task. The per-
setting reports (study/report/second/goals-*) hold the IQMs and curves. Printed as Markdown.

    python3 study/goals_trend.py
"""

import bisect
import random
from pathlib import Path

from finished_runs import best_baseline, finished, mean_sd, success

SECOND = Path(__file__).parent / "second"
SEEDS = range(10)
REPLICATES = 10_000
# Each benchmark's settings: (goals per goal state, goals, the goals-2 sweep's stem or None for
# Table I's runs), B1 and B2.
SETTINGS = {
    "object-manipulation": ([(1, 24, None), (4, 96, "om-goals96"), (16, 384, "om-goals384")], (20000, 30000)),
    "object-search": ([(1, 6, None), (4, 24, "os-goals24"), (8, 48, "os-goals48")], (40000, 60000)),
}
NAMES = {"object-manipulation": "Object Manipulation", "object-search": "Object Search"}
METHOD_NAMES = {"pi-goal": "PI-Goal", "dqn": "DQN", "rad": "RAD", "curl": "CURL", "vae": "VAE", "ib": "IB"}


def runs(env, stem, method):
    """The finished runs of `method` at seeds 0-9 in the goals-2 sweep `stem`, or in Table I's."""
    sweep = SECOND / ("table1" if stem is None else "goals") / (f"{env}-{method}" if stem is None else f"{stem}-{method}")
    found = (sweep / "runs" / f"{env}-small-{method}-s{seed}" for seed in SEEDS)
    return [run for run in found if finished(run)]


def improvement(xs, ys):
    """P(X > Y) over all pairs, ties counting half."""
    ys = sorted(ys)
    wins = sum(bisect.bisect_left(ys, x) + 0.5 * (bisect.bisect_right(ys, x) - bisect.bisect_left(ys, x)) for x in xs)
    return wins / (len(xs) * len(ys))


def interval(xs, ys, rng):
    """The 95% percentile bootstrap interval of P(X > Y), each side resampled on its own."""
    draws = sorted(
        improvement(rng.choices(xs, k=len(xs)), rng.choices(ys, k=len(ys))) for _ in range(REPLICATES)
    )
    return draws[int(0.025 * REPLICATES)], draws[int(0.975 * REPLICATES) - 1]


def table(methods, env, budget):
    settings, steps = SETTINGS[env]
    step = steps[budget]
    rivals = methods[1:]
    print(f"\n{NAMES[env]} `small`, greedy success at B{budget + 1} ({step} steps):\n")
    header = ["goals per goal state", "goals", *(METHOD_NAMES[m] for m in methods)]
    header += [f"P(PI-Goal > {METHOD_NAMES[r]})" for r in rivals]
    print("| " + " | ".join(header) + " |")
    print("|---" * len(header) + "|")
    for per_state, goals, stem in settings:
        scores = {}
        for method in methods:
            values = [success(run, step) for run in runs(env, stem, method)]
            scores[method] = [v for v in values if v is not None]
        cells = [f"{mean_sd(scores[m])} ({len(scores[m])})" for m in methods]
        for rival in rivals:
            ours, theirs = scores[methods[0]], scores[rival]
            if ours and theirs:
                low, high = interval(ours, theirs, random.Random(f"{env} B{budget + 1} {per_state} {rival}"))
                cells.append(f"{improvement(ours, theirs):.3f} [{low:.3f}, {high:.3f}]")
            else:
                cells.append("–")
        print(f"| {per_state} | {goals} | " + " | ".join(cells) + " |")


def main():
    methods = ["pi-goal", "dqn", "rad", best_baseline(SECOND)]
    print(
        f"Goals per goal state (PLAN.md, Part 2, item 2): {METHOD_NAMES[methods[3]]} is Table I's best other arm "
        "(study/second/tuned.tsv). A cell is mean ± sd over the finished seeds (their number in brackets); "
        "P(PI-Goal > X) over all seed pairs, ties counting half, with its 95% bootstrap interval; "
        "a dash is an arm with no finished run yet."
    )
    for env in SETTINGS:
        for budget in (0, 1):
            table(methods, env, budget)


if __name__ == "__main__":
    main()
