"""pigoal's worlds as Gymnasium environments: ``PigoalEnv`` (a ``gymnasium.Env``) and
``PigoalVectorEnv`` (a ``gymnasium.vector.VectorEnv``), over a ``pigoal env export`` file.

The semantics are pigoal's: the agent sees its observation (a grey image or a vector) and the goal input
of the commanded goal, and is told only whether that goal is reached now (reward 1,
terminated, ``info["is_success"]``). It never gets goal ids: ``info`` says nothing else.

Episodes draw from ChaCha8 stream ``stream`` of the reset seed, as environment ``stream`` of a
pigoal ``VecEnv`` seeded with that seed does, so the same seed and actions give pigoal's own
observations and rewards, bit for bit.
"""

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .mdp import GoalMdp
from .rng import ChaCha8


def _space(rows):
    """The space of one row of a world's observations or goal inputs: images uint8 (1, H, W);
    vectors float32 in [-1, 1] where every component lies there (unit-norm sentence
    embeddings, as pigoal's text goals), unbounded otherwise."""
    if rows.dtype == np.uint8:
        return spaces.Box(0, 255, (1, *rows.shape[1:]), np.uint8)
    bound = 1.0 if len(rows) and np.abs(rows).max() <= 1.0 else np.inf
    return spaces.Box(-bound, bound, rows.shape[1:], np.float32)


def _row(rows, index):
    """A fresh copy of one row, in its space's shape."""
    row = rows[index]
    return row[None].copy() if row.dtype == np.uint8 else row.copy()


class PigoalEnv(gymnasium.Env):
    """One environment: ``reset()`` commands a goal of the pool, ``step(a)`` moves.

    Observations are ``{"observation": ..., "goal": the goal input}``, each uint8 (1, H, W) for an
    image or float32 (D,) for a vector (a text goal's embedding, a world's state vectors). Every
    observation is a fresh array, so changing one in place changes nothing else.

    ``reset(seed=s)`` restarts the episode generator from ``s``; ``reset()`` continues it, and
    an environment never seeded draws its seed at random, as Gymnasium asks. ``goals_in_turn``
    commands those goals in order, cycling, instead of drawing them: pigoal's evaluation.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, mdp, pool="train", stream=0, goals_in_turn=None, render_mode=None):
        self.mdp = mdp if isinstance(mdp, GoalMdp) else GoalMdp(mdp)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']} or None")
        if render_mode is not None and self.mdp.observations.dtype != np.uint8:
            raise ValueError(f"render_mode {render_mode!r} draws image observations; this world's are vectors "
                             "(accepted: None)")
        self.render_mode = render_mode
        self._goals = self.mdp.pool(pool)
        self._in_turn = None if goals_in_turn is None else [int(g) for g in goals_in_turn]
        self._stream = int(stream)
        self._rng = None
        self._episodes = 0
        self._goal = None
        self._state = None
        self._steps = 0
        self.observation_space = spaces.Dict(
            {"observation": _space(self.mdp.observations), "goal": _space(self.mdp.goal_inputs)}
        )
        self.action_space = spaces.Discrete(self.mdp.num_actions)

    def _observation(self):
        return {"observation": _row(self.mdp.observations, self._state), "goal": _row(self.mdp.goal_inputs, self._goal)}

    def reset(self, *, seed=None, options=None):
        if options:
            raise ValueError(f"unknown reset options {sorted(options)} (PigoalEnv accepts none)")
        _check_seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            self._rng = ChaCha8(seed, self._stream)
        elif self._rng is None:
            self._rng = ChaCha8(int(self.np_random.integers(2**63)), self._stream)
        if self._in_turn is None:
            self._goal = int(self._goals[self._rng.below(len(self._goals))])
        else:
            self._goal = self._in_turn[self._episodes % len(self._in_turn)]
        self._episodes += 1
        # Rejection sampling, as pigoal's: the reader refuses a goal that holds in every state,
        # so a start exists, and each draw finds one with probability 1/S at least.
        while True:
            state = self._rng.below(self.mdp.num_states)
            if not self.mdp.goal_holds(self._goal, state):
                break
        self._state, self._steps = state, 0
        return self._observation(), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise TypeError(f"action {action!r} is a {type(action).__name__}; accepted: an int in 0..{self.action_space.n - 1}")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        self._state = int(self.mdp.transitions[self._state, int(action)])
        self._steps += 1
        reached = self.mdp.goal_holds(self._goal, self._state)
        truncated = not reached and self._steps >= self.mdp.max_steps
        observation = self._observation()
        if reached or truncated:
            self._state = None
        return observation, float(reached), reached, truncated, {"is_success": reached}

    def render(self):
        """The last observation as an RGB image, (H, W, 3) uint8."""
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return np.repeat(self.mdp.observations[self._state][..., None], 3, axis=2)


class PigoalVectorEnv(VectorEnv):
    """``num_envs`` environments in lock step, as pigoal's ``VecEnv``: environment i draws
    from stream i of one seed, and resets in the step that ends its episode
    (``AutoresetMode.SAME_STEP``: ``infos["final_obs"][i]`` and ``infos["final_info"]`` hold
    the ended episode's last observation and info where ``infos["_final_obs"][i]``);
    ``infos["is_success"]`` is the step's, for the environments whose episode goes on.

    ``reset(seed=s)`` seeds every environment with ``s`` (each on its own stream), which is
    what makes the episodes pigoal's; a list gives each its own seed.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, mdp, num_envs, pool="train"):
        mdp = mdp if isinstance(mdp, GoalMdp) else GoalMdp(mdp)
        self.envs = [PigoalEnv(mdp, pool, stream) for stream in range(num_envs)]
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def _stack(self, observations):
        return {key: np.stack([o[key] for o in observations]) for key in ("observation", "goal")}

    def reset(self, *, seed=None, options=None):
        seeds = seed if isinstance(seed, (list, tuple)) else [seed] * self.num_envs
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
        observations = [env.reset(seed=s, options=options)[0] for env, s in zip(self.envs, seeds)]
        return self._stack(observations), {}

    def step(self, actions):
        observations, rewards, terminated, truncated, infos = [], [], [], [], {}
        for i, (env, action) in enumerate(zip(self.envs, actions)):
            observation, reward, term, trunc, info = env.step(int(action))
            if term or trunc:
                infos = self._add_info(infos, {"final_obs": observation, "final_info": info}, i)
                observation, info = env.reset()
            infos = self._add_info(infos, info, i)
            observations.append(observation)
            rewards.append(reward)
            terminated.append(term)
            truncated.append(trunc)
        return self._stack(observations), np.array(rewards), np.array(terminated), np.array(truncated), infos


def _check_seed(seed):
    """A reset seed is None or an int that pigoal's generator takes (64 bits, unsigned)."""
    if seed is None:
        return
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed {seed!r} is a {type(seed).__name__}; accepted: None or an int from 0 to 2**64 - 1")
    if not 0 <= int(seed) < 2**64:
        raise ValueError(f"seed {seed} is out of range; accepted: None or an int from 0 to 2**64 - 1")
