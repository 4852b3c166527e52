"""The machine time the study's finished runs took, beside PLAN.md's estimate ("Machine-hours").

A run's time is what its metrics.csv says it trained: each logged interval's environment steps
over that interval's steps per second (`sps`, evaluation included), summed, as `pigoal` reads a
run's measured speed. A run resumed in a later session thus does not count the hours between
the sessions, which its provenance.json's `started` to its status.json's last `updated` would
(the second edition's sweeps resume runs from their checkpoints; the first edition's started an
interrupted run again, and its runs' two measures agree to 0.1%). Only finished runs count.
Machine-hours are run-hours over the runs trained at once, two on the study's 2-core machine.
Printed as Markdown: a table per edition (the first under study/, the second under
study/second/), one row per part.

    python3 study/machine_hours.py [RUNS_AT_ONCE]
"""

import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

PARTS = {
    "tuning": "tuning (1 seed)",
    "table1": "Table I",
    "figures": "Tier 2 (Figs. 3b, 5, 6)",
    "extras": "Tier 3 (the extras)",
}
# The second edition's parts (PLAN.md, Part 2, "The grid").
SECOND_PARTS = {
    "tuning": "tuning (2 seeds)",
    "table1": "Table I, 7 arms",
    "pretrain": "ψ pre-training",
    "goals": "goals per goal state",
    "figures": "Figs. 3b, 5, 6",
}


def run_hours(run):
    """The hours the run trained, from its metrics.csv, or None while it has not finished."""
    status = json.loads((run / "status.json").read_text())
    if status.get("state") != "finished":
        return None
    seconds, previous = 0.0, 0.0
    with open(run / "metrics.csv", newline="") as metrics:
        for row in csv.DictReader(metrics):
            step, speed = float(row["env_steps"]), float(row["sps"] or 0)
            if step > previous and speed > 0:
                seconds += (step - previous) / speed
            previous = step
    return seconds / 3600


def tally(study, parts):
    """Per part of the edition under `study`: its finished runs and their run-hours."""
    hours, runs = defaultdict(float), defaultdict(int)
    for status in sorted(study.glob("*/*/runs/*/status.json")):
        part = status.relative_to(study).parts[0]
        if part not in parts:
            continue
        run = run_hours(status.parent)
        if run is not None:
            hours[part] += run
            runs[part] += 1
    return runs, hours


def table(study, parts, runs_at_once):
    runs, hours = tally(study, parts)
    print(f"| part | finished runs | run-hours | machine-hours ({runs_at_once} runs at once) |")
    print("|---|---|---|---|")
    for part, name in parts.items():
        if runs[part]:
            print(f"| {name} | {runs[part]} | {hours[part]:.1f} | {hours[part] / runs_at_once:.1f} |")
    total = sum(hours.values())
    print(f"| **all** | {sum(runs.values())} | {total:.1f} | **{total / runs_at_once:.1f}** |")


def main():
    runs_at_once = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    study = Path(__file__).parent
    print("The first edition (study/):\n")
    table(study, PARTS, runs_at_once)
    print("\nThe second edition (study/second/):\n")
    table(study / "second", SECOND_PARTS, runs_at_once)


if __name__ == "__main__":
    main()
