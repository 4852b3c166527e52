"""pigoal from Python: PI-Goal and its baselines on your own Gymnasium environment, with the
calls Stable-Baselines3 users know, and pigoal's benchmarks as Gymnasium environments
(``pigoal_env``, installed with this package).

    import pigoal
    model = pigoal.PIGoal(env, seed=0).learn(20_000)
    print(pigoal.evaluate(model, env, n_episodes=100))

The environment contract is in ``pigoal.contract``, a Gymnasium-Robotics ``GoalEnv`` goes in
through ``pigoal.wrappers.GoalEnvAdapter``; docs/python.md has the whole guide.
"""

from . import wrappers
from ._native import defaults
from ._native import methods as _methods
from .evaluate import evaluate
from .model import CURL, DQN, IB, RAD, VAE, Model, PIGoal, load, make

#: Every method's name, as ``make`` and the command line take them.
METHODS = tuple(_methods())

__all__ = ["CURL", "DQN", "IB", "METHODS", "Model", "PIGoal", "RAD", "VAE", "defaults", "evaluate", "load", "make",
           "wrappers"]
