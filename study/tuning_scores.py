"""The tuning scores of PLAN.md, "Tuning" (and Part 2's "Tuning, again"), from the finished
runs under study/tuning (or study/second/tuning).

Per run, the mean greedy success of its last three evaluations (0.8, 0.9 and 1.0 × B1); per
method and configuration, the IQM of its runs' scores over the tuning benchmarks and seeds (the
first edition: one seed on two benchmarks, so their mean; the second: two seeds on two, so the
mean of the middle two). The highest complete configuration per method is marked "best"; a tie
goes to the configuration study/run.sh lists first (the lower learning rate, then the first
coefficient value). A configuration missing runs (a benchmark or a tuning seed that any run
under the folder has) is marked and not chosen. The benchmarks' columns are the mean over seeds.

    python3 study/tuning_scores.py [study/tuning | study/second/tuning]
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


def order(key):
    """study/run.sh's order of a (method, configuration): the method, then the values."""
    values = [float(v) for v in re.findall(r"=([0-9.]+(?:e-?[0-9]+)?)", key[1])]
    return key[0], values


def is_complete(runs, seeds):
    return all((b, seed) in runs for b in BENCHMARKS for seed in seeds)


def choose(root):
    """Every configuration's runs' scores by (benchmark, seed), the tuning seeds seen, and each
    method's best complete configuration with its score."""
    scores = defaultdict(dict)
    seeds = set()
    for status in sorted(root.glob("*/runs/*/status.json")):
        if json.loads(status.read_text()).get("state") != "finished":
            continue
        run = status.parent
        match = re.fullmatch(r"(object-manipulation|object-search)-small-(.+?)-(learning_rate=.+)-s(\d+)", run.name)
        if not match:
            raise SystemExit(f"{run}: not a tuning run's name")
        benchmark, method, configuration, seed = match.groups()
        seeds.add(int(seed))
        scores[(method, configuration)][(benchmark, int(seed))] = run_score(run / "metrics.csv")
    best = {}
    for key in sorted(scores, key=order):
        score = iqm(list(scores[key].values()))
        if is_complete(scores[key], seeds) and (key[0] not in best or score > best[key[0]][1]):
            best[key[0]] = (key, score)
    return scores, seeds, best


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "study/tuning")
    scores, seeds, best = choose(root)
    print(f"{'method':<14} {'configuration':<48} {'OM':>6} {'OS':>6} {'score':>6}  (seeds {sorted(seeds)})")
    for key in sorted(scores, key=order):
        runs = scores[key]
        mark = "best" if best.get(key[0], (None,))[0] == key else ""
        if not is_complete(runs, seeds):
            mark = "(incomplete)"
        cells = []
        for b in BENCHMARKS:
            values = [v for (benchmark, _), v in runs.items() if benchmark == b]
            cells.append(f"{sum(values) / len(values):.3f}" if values else "—")
        print(f"{key[0]:<14} {key[1]:<48} {cells[0]:>6} {cells[1]:>6} {iqm(list(runs.values())):.3f} {mark}")


if __name__ == "__main__":
    main()
