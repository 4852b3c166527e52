"""Wrappers that put other libraries' environments in pigoal's contract (``pigoal.contract``).

``GoalEnvAdapter`` takes a Gymnasium-Robotics ``GoalEnv`` (a ``Dict`` observation of
``"observation"``, ``"achieved_goal"`` and ``"desired_goal"``) to the observation and the goal
that pigoal's agents see.
"""

from __future__ import annotations

import gymnasium
from gymnasium import spaces

GOAL_ENV_KEYS = ("observation", "achieved_goal", "desired_goal")


class GoalEnvAdapter(gymnasium.ObservationWrapper):
    """A ``GoalEnv`` as pigoal's contract has it: ``{"observation": ..., "goal": desired_goal}``.

    ``achieved_goal`` is dropped. A ``GoalEnv`` computes it from the state: it is the mapping
    g = m(s) from states to goals that the paper's setting keeps from the agent (section III),
    and handing it over would tell the agent where each state lies in the goal space, which is
    what PI-Goal's premise says the agent cannot read. The agent
    learns which states are goal states only from the steps where ``info["is_success"]`` is
    true, which Gymnasium-Robotics' environments set; an environment that does not set it is
    refused by pigoal's contract, since ``compute_reward``'s scale differs from task to task.
    """

    def __init__(self, env: gymnasium.Env):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or any(key not in space.spaces for key in GOAL_ENV_KEYS):
            have = sorted(space.spaces) if isinstance(space, spaces.Dict) else type(space).__name__
            raise ValueError(f"the observation space has {have}; accepted: a GoalEnv's Dict of "
                             f"{', '.join(GOAL_ENV_KEYS)}")
        self.observation_space = spaces.Dict({"observation": space["observation"], "goal": space["desired_goal"]})

    def observation(self, observation):
        return {"observation": observation["observation"], "goal": observation["desired_goal"]}
