"""The random policy's success on every world the extras (PLAN.md, "Tier 3") train in, with Table
I's worlds of the same benchmarks: the floor that RESULTS.md reads the extras' success against,
held-out goals above all. `pigoal env check` computes it exactly, as an absorbing Markov chain,
from the world that a finished run's [env] table describes, so the figure is that of the very
world the runs saw. Printed as Markdown.

    python3 study/random_policy.py [PIGOAL]    # PIGOAL defaults to target/release/pigoal
"""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

from extras_pairs import BENCHMARK_NAMES, GOAL_COUNTS
from finished_runs import finished

STUDY = Path(__file__).parent
LINE = re.compile(r"random policy success rate .*: train ([0-9.]+), held-out ([0-9.]+|-)")


def worlds(study, env):
    """(label, sweep) for each of `env`'s worlds in the extras, Table I's among them, in order."""
    short, counts = GOAL_COUNTS[env]
    noun = "questions" if env == "embodied-qa" else "goals"
    for count, stem in counts:
        if stem is None:
            yield f"{count} {noun} (Table I)", study / "table1" / f"{env}-pi-goal"
        else:
            yield f"{count} {noun}", study / "extras" / f"{short}-{stem}-pi-goal"
    yield f"held-out {noun}", study / "extras" / f"{short}-heldout-pi-goal"


def world_of(sweep):
    """The [env] table of a finished run of `sweep`, or None while it has none."""
    for run in sorted((sweep / "runs").glob("*")):  # none where the sweep has not started
        if finished(run):
            return tomllib.loads((run / "config.toml").read_text())["env"]
    return None


def env_check_flags(world):
    """`pigoal env check` flags that build `world`; an empty value is the preset's default."""
    flags = ["--env", world["env"], "--preset", "small"]
    for key, value in world.items():
        if key != "env" and value != "":
            flags += ["--set", f"{key}={value}"]
    return flags


def random_success(pigoal, world):
    """(training goals, held-out goals or None) of the random policy in `world`."""
    done = subprocess.run([pigoal, "env", "check", *env_check_flags(world)], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"pigoal env check failed on {world}: {done.stderr.strip()}")
    found = LINE.search(done.stdout)
    if found is None:
        raise SystemExit(f"pigoal env check printed no random-policy line for {world}")
    train, held_out = found.groups()
    return float(train), None if held_out == "-" else float(held_out)


def table(study, pigoal):
    print("The random policy's success (uniform actions, exact) in each world the extras and Table I")
    print("train in, from `pigoal env check` on a finished run's [env] table.\n")
    print("| benchmark | world | goals (training + held out) | training goals | held-out goals |")
    print("|---|---|---|---|---|")
    for env in GOAL_COUNTS:
        for label, sweep in worlds(study, env):
            world = world_of(sweep)
            if world is None:
                continue
            train, held_out = random_success(pigoal, world)
            held = world.get("held_out_goals", 0)
            split = f"{world['goals'] - held} + {held}"
            held_cell = "–" if held_out is None else f"{held_out:.3f}"
            print(f"| {BENCHMARK_NAMES[env]} | {label} | {split} | {train:.3f} | {held_cell} |")


def main():
    table(STUDY, sys.argv[1] if len(sys.argv) > 1 else str(STUDY.parent / "target/release/pigoal"))


if __name__ == "__main__":
    main()
