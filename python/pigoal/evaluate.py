"""``evaluate(model, env, n_episodes)``: the greedy policy's success rate, as ``pigoal eval``
measures it: the share of episodes whose commanded goal was reached (``info["is_success"]``)."""

from __future__ import annotations

import numpy as np

from .contract import check
from .stepping import Stepper


def evaluate(model, env, n_episodes: int = 100, seed: int | None = None) -> float:
    """The share of ``n_episodes`` greedy episodes on ``env`` that reach their goal. With a
    vector env, each of its environments runs its share of the episodes (as SB3's
    ``evaluate_policy`` does), so that short episodes are not over-counted."""
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes = {n_episodes!r}; accepted: a positive int")
    contract = check(env)
    if not contract.same_spaces(model.contract):
        raise ValueError(f"the env's spaces are {contract.describe()}; accepted: the model's, "
                         f"{model.contract.describe()}")
    n = contract.num_envs
    targets = np.array([(n_episodes + i) // n for i in range(n)])
    counts = np.zeros(n, dtype=int)
    successes = 0
    stepper = Stepper(env, contract)
    observations, goals = stepper.reset(seed)
    while (counts < targets).any():
        actions = model._learner.greedy(observations, goals)
        step = stepper.step(actions)
        for i in np.flatnonzero(step.reached | step.truncated):
            if counts[i] < targets[i]:
                counts[i] += 1
                successes += int(step.reached[i])
        observations, goals = step.observations, step.goals
    return successes / int(targets.sum())
