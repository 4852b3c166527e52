"""Gymnasium-style environments over a ``pigoal env export`` file.

The semantics are pigoal's own: the agent sees its observation (a grey image) and the goal
input of the commanded goal, and is told only whether that goal is reached now (reward 1,
terminated). It never gets goal ids: ``info`` carries nothing about the goal.
"""

import json

import numpy as np

from .rng import ChaCha8

FORMAT = "pigoal-mdp/1"


class GoalMdp:
    """The arrays of an export: observations, transitions, goal inputs and goal states."""

    def __init__(self, path):
        with np.load(path) as data:
            arrays = {name: data[name] for name in data.files}
        self.metadata = json.loads(bytes(arrays["metadata"]).decode("utf-8"))
        if self.metadata.get("format") != FORMAT:
            raise ValueError(f"{path}: format {self.metadata.get('format')!r} is not {FORMAT!r}")
        self.observations = arrays["observations"]
        self.transitions = arrays["transitions"].astype(np.int64)
        self.goal_inputs = arrays["goal_inputs"]
        offsets = arrays["goal_state_offsets"].astype(np.int64)
        states = arrays["goal_states"].astype(np.int64)
        self._goal_states = [frozenset(states[offsets[g]:offsets[g + 1]].tolist()) for g in range(len(offsets) - 1)]
        self.train_goals = arrays["train_goals"].astype(np.int64)
        self.held_out_goals = arrays["held_out_goals"].astype(np.int64)
        self.max_steps = int(arrays["max_steps"])
        self.layout_seed = int(arrays["layout_seed"])
        self.num_states, self.num_actions = self.transitions.shape

    def goal_holds(self, goal, state):
        return state in self._goal_states[goal]

    def pool(self, name):
        goals = {"train": self.train_goals, "held-out": self.held_out_goals}.get(name)
        if goals is None:
            raise ValueError(f"unknown goal pool {name!r} (accepted: train, held-out)")
        if len(goals) == 0:
            raise ValueError(f"{self.metadata['env']} has no {name} goals")
        return goals


class PigoalEnv:
    """One environment: ``reset()`` commands a goal of the pool, ``step(a)`` moves.

    Episodes draw from ChaCha8 stream ``stream`` of ``seed``, as environment ``stream`` of a
    pigoal ``VecEnv`` seeded with ``seed`` does, so the same seed and actions give pigoal's
    observations and rewards. ``goals_in_turn`` commands those goals in order instead, as
    pigoal's evaluation does.
    """

    def __init__(self, mdp, pool="train", seed=0, stream=0, goals_in_turn=None):
        self.mdp = mdp if isinstance(mdp, GoalMdp) else GoalMdp(mdp)
        self._goals = self.mdp.pool(pool)
        # Evaluation: these goals commanded in this order, cycling; only starts are drawn.
        self._in_turn = None if goals_in_turn is None else [int(g) for g in goals_in_turn]
        self._episodes = 0
        self._stream = stream
        self._rng = ChaCha8(seed, stream)
        self._goal = None
        self._state = None
        self._steps = 0
        self.action_space_n = self.mdp.num_actions
        self.observation_shape = self.mdp.observations.shape[1:]
        self.goal_shape = self.mdp.goal_inputs.shape[1:]

    def _observation(self):
        return {"observation": self.mdp.observations[self._state], "goal": self.mdp.goal_inputs[self._goal]}

    def reset(self, *, seed=None):
        """Starts an episode; ``seed`` restarts the generator (stream kept)."""
        if seed is not None:
            self._rng = ChaCha8(seed, self._stream)
        if self._in_turn is None:
            self._goal = int(self._goals[self._rng.below(len(self._goals))])
        else:
            self._goal = self._in_turn[self._episodes % len(self._in_turn)]
        self._episodes += 1
        while True:
            state = self._rng.below(self.mdp.num_states)
            if not self.mdp.goal_holds(self._goal, state):
                break
        self._state, self._steps = state, 0
        return self._observation(), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not 0 <= action < self.mdp.num_actions:
            raise ValueError(f"action {action} out of range 0..{self.mdp.num_actions}")
        self._state = int(self.mdp.transitions[self._state, action])
        self._steps += 1
        reached = self.mdp.goal_holds(self._goal, self._state)
        truncated = not reached and self._steps >= self.mdp.max_steps
        return self._observation(), float(reached), reached, truncated, {}


class VecEnv:
    """N environments in lock step with automatic reset, as pigoal's ``VecEnv``: after a step
    that ended an episode, slot i holds the next episode's first observation, and
    ``info["final_observation"]`` the last one of the finished episode."""

    def __init__(self, mdp, num_envs, seed=0, pool="train"):
        mdp = mdp if isinstance(mdp, GoalMdp) else GoalMdp(mdp)
        self.envs = [PigoalEnv(mdp, pool, seed, stream) for stream in range(num_envs)]
        self._last = [env.reset()[0] for env in self.envs]

    def observations(self):
        return np.stack([o["observation"] for o in self._last]), np.stack([o["goal"] for o in self._last])

    def step(self, actions):
        rewards, terminated, truncated, finals = [], [], [], []
        for i, (env, action) in enumerate(zip(self.envs, actions)):
            obs, reward, term, trunc, _ = env.step(int(action))
            finals.append(obs["observation"] if term or trunc else None)
            if term or trunc:
                obs, _ = env.reset()
            self._last[i] = obs
            rewards.append(reward)
            terminated.append(term)
            truncated.append(trunc)
        observations, goals = self.observations()
        info = {"final_observation": finals}
        return observations, goals, np.array(rewards), np.array(terminated), np.array(truncated), info
