"""The tuning scores of PLAN.md, "Tuning", from the finished runs under study/tuning.

Per run, the mean greedy success of its last three evaluations (0.8, 0.9 and 1.0 × B1); per
method and configuration, the IQM of its runs' scores over the tuning benchmarks (one seed on
two benchmarks: their mean). The highest complete configuration per method is marked "best";
a tie goes to the configuration study/run.sh lists first (the lower learning rate, then the
first coefficient value). A configuration missing runs is marked and not chosen.

    python3 study/tuning_scores.py [study/tuning]
"""

import csv
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

BENCHMARKS = ("object-manipulation", "object-search")


def iqm(values):
    values = sorted(values)
    cut = len(values) // 4
    middle = values[cut:len(values) - cut]
    return sum(middle) / len(middle)


def run_score(metrics):
    with open(metrics) as f:
        evaluations = [float(row["eval_success_rate"]) for row in csv.DictReader(f) if row["eval_success_rate"]]
    return sum(evaluations[-3:]) / 3


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "study/tuning")
    scores = defaultdict(dict)  # (method, configuration) -> {benchmark: score}
    for status in sorted(root.glob("*/runs/*/status.json")):
        if json.loads(status.read_text()).get("state") != "finished":
            continue
        run = status.parent
        match = re.fullmatch(r"(object-manipulation|object-search)-small-(.+?)-(learning_rate=.+)-s\d+", run.name)
        if not match:
            raise SystemExit(f"{run}: not a tuning run's name")
        benchmark, method, configuration = match.groups()
        scores[(method, configuration)][benchmark] = run_score(run / "metrics.csv")

    def order(key):
        values = [float(v) for v in re.findall(r"=([0-9.]+(?:e-?[0-9]+)?)", key[1])]
        return key[0], values

    best = {}
    for key in sorted(scores, key=order):
        complete = all(b in scores[key] for b in BENCHMARKS)
        score = iqm(list(scores[key].values()))
        if complete and (key[0] not in best or score > best[key[0]][1]):
            best[key[0]] = (key, score)
    print(f"{'method':<10} {'configuration':<48} {'OM':>6} {'OS':>6} {'score':>6}")
    for key in sorted(scores, key=order):
        runs = scores[key]
        mark = "best" if best.get(key[0], (None,))[0] == key else ""
        if not all(b in runs for b in BENCHMARKS):
            mark = "(incomplete)"
        cells = [f"{runs[b]:.3f}" if b in runs else "—" for b in BENCHMARKS]
        print(f"{key[0]:<10} {key[1]:<48} {cells[0]:>6} {cells[1]:>6} {iqm(list(runs.values())):.3f} {mark}")


if __name__ == "__main__":
    main()
