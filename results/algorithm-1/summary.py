"""The tables of results/algorithm-1/README.md, from the runs under results/algorithm-1/ENV/ARM/:
for each benchmark, the greedy success at each evaluation (mean ± sd over seeds 100-102, the
seeds that have reached that step), the mean success over all evaluations, and each arm's
logged losses over its last interval.

    python3 results/algorithm-1/summary.py
"""

import csv
import glob
import os
import statistics

HERE = os.path.dirname(os.path.abspath(__file__))


def rows(run):
    with open(os.path.join(run, "metrics.csv")) as f:
        return list(csv.DictReader(f))


def mean_sd(values):
    if not values:
        return ""
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.3f} ± {sd:.3f} ({len(values)})"


def table(env):
    arms = sorted(d for d in os.listdir(os.path.join(HERE, env)) if os.path.isdir(os.path.join(HERE, env, d)))
    runs = {arm: [rows(r) for r in sorted(glob.glob(os.path.join(HERE, env, arm, "*-s*"))) if os.path.exists(os.path.join(r, "metrics.csv"))] for arm in arms}
    steps = sorted({int(r["env_steps"]) for seeds in runs.values() for seed in seeds for r in seed if r["eval_success_rate"]})
    print(f"\n{env}: greedy success (mean ± sd over seeds, count)\n")
    print("| steps | " + " | ".join(arms) + " |")
    print("|---|" + "---|" * len(arms))
    for step in steps:
        cells = []
        for arm in arms:
            values = [float(r["eval_success_rate"]) for seed in runs[arm] for r in seed if int(r["env_steps"]) == step and r["eval_success_rate"]]
            cells.append(mean_sd(values))
        print(f"| {step} | " + " | ".join(cells) + " |")
    print(f"\n{env}: mean greedy success over all evaluations (the area under each seed's curve, mean ± sd over seeds)\n")
    for arm in arms:
        areas = [statistics.mean(float(r["eval_success_rate"]) for r in seed if r["eval_success_rate"]) for seed in runs[arm] if seed]
        last = min((int(seed[-1]["env_steps"]) for seed in runs[arm] if seed), default=0)
        print(f"- {arm} (to {last} steps): {mean_sd(areas)}")
    print(f"\n{env}: losses over each arm's last logged interval (mean over seeds; empty: not computed)\n")
    for arm in arms:
        last = [seed[-1] for seed in runs[arm] if seed]
        if not last:
            continue
        losses = [k for k in last[0] if k.startswith("losses/")]
        parts = []
        for loss in losses:
            values = [float(r[loss]) for r in last if r[loss]]
            parts.append(f"{loss[7:]} {statistics.mean(values):.4f}" if values else f"{loss[7:]} –")
        print(f"- {arm} at {last[0]['env_steps']} steps: " + ", ".join(parts))


def main():
    for env in sorted(d for d in os.listdir(HERE) if os.path.isdir(os.path.join(HERE, d))):
        table(env)


if __name__ == "__main__":
    main()
