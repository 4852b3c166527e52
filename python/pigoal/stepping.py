"""Steps a Gymnasium environment (one ``gymnasium.Env``, or a ``VectorEnv`` in any autoreset
mode) in lock step and hands the learner what it takes: the observations to act on next, the
last observation of each episode that ended, the goals now running, and whether each
environment's step reached its goal or ended without it. A vector env that does not reset in
the step (``NEXT_STEP``, ``DISABLED``) has its ended environments reset at once by a masked
``reset``, so every environment acts in every step, as in ``SAME_STEP``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contract import Contract


@dataclass
class Step:
    observations: np.ndarray
    final_observations: np.ndarray
    goals: np.ndarray
    reached: np.ndarray
    truncated: np.ndarray


class Stepper:
    """The environment ``env`` of ``contract``, with its arrays in the learner's form."""

    def __init__(self, env, contract: Contract):
        self.env = env
        self.contract = contract
        self._observations = None
        self._goals = None

    def reset(self, seed: int | None) -> tuple[np.ndarray, np.ndarray]:
        """Resets every environment (from ``seed`` where given) and returns the first
        observations and goals."""
        observation, _ = self.env.reset(seed=seed)
        if not self.contract.vectorised:
            observation = _batched(observation)
        self._observations, self._goals = self._rows(observation)
        return self._observations, self._goals

    def current(self) -> tuple[np.ndarray, np.ndarray]:
        """The observations and goals the environments act on now."""
        return self._observations, self._goals

    def step(self, actions: np.ndarray) -> Step:
        step = self._vector_step(actions) if self.contract.vectorised else self._single_step(int(actions[0]))
        self._observations, self._goals = step.observations, step.goals
        return step

    def _single_step(self, action: int) -> Step:
        observation, _, terminated, truncated, info = self.env.step(action)
        success = bool(info.get("is_success", False))
        observations, goals = self._rows(_batched(observation))
        final = observations
        if terminated or truncated:
            observation, _ = self.env.reset()
            observations, goals = self._rows(_batched(observation))
        ended = success or terminated or truncated
        return Step(observations, final, goals, np.array([success]), np.array([ended and not success]))

    def _vector_step(self, actions: np.ndarray) -> Step:
        observation, _, terminated, truncated, info = self.env.step(np.asarray(actions))
        observations, goals = self._rows(observation)
        final = observations.copy()
        n = self.contract.num_envs
        success = _flags(info, "is_success", n)
        ended_by_env = np.asarray(terminated, dtype=bool) | np.asarray(truncated, dtype=bool)
        if ended_by_env.any() and self.contract.same_step:
            finished_success = _flags(info.get("final_info", {}), "is_success", n)
            success = np.where(ended_by_env, finished_success, success)
            final_obs = info["final_obs"]
            for env in np.flatnonzero(ended_by_env):
                rows, _ = self._rows(_batched(final_obs[env]))
                final[env] = rows[0]
        elif ended_by_env.any():
            # The step's observations are the ended episodes' last: reset those environments now.
            observation, _ = self.env.reset(options={"reset_mask": ended_by_env})
            observations, goals = self._rows(observation)
        ended = success | ended_by_env
        return Step(observations, final, goals, success, ended & ~success)

    def _rows(self, observation) -> tuple[np.ndarray, np.ndarray]:
        try:
            return (self.contract.observation.rows(observation["observation"]),
                    self.contract.goal.rows(observation["goal"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"the environment returned an observation its space does not describe ({error}); "
                             "accepted: a dict with 'observation' and 'goal' of the spaces' shapes") from error


def _batched(observation: dict) -> dict:
    """One environment's observation as a batch of one."""
    return {key: np.asarray(value)[None] for key, value in observation.items()}


def _flags(info: dict, key: str, n: int) -> np.ndarray:
    """``info[key]`` of a vector env as ``n`` booleans, false where its mask is false."""
    if key not in info:
        return np.zeros(n, dtype=bool)
    values = np.asarray(info[key], dtype=bool)
    mask = np.asarray(info.get("_" + key, np.ones(n, dtype=bool)), dtype=bool)
    return values & mask
