"""pigoal's goal-conditioned worlds from Python: Gymnasium environments over ``pigoal env
export`` files (``PigoalEnv``, ``PigoalVectorEnv``, and ids such as
``pigoal/ObjectSearch-small-v0``), with pigoal's episodes bit for bit; and ``write_mdp``, which
writes a user's own finite world in the same ``pigoal-mdp/1`` format."""

from .env import PigoalEnv, PigoalVectorEnv
from .mdp import FORMAT, GoalMdp, write_mdp
from .registration import WORLDS, register_envs, world_digest
from .rng import ChaCha8

register_envs()

__all__ = ["FORMAT", "WORLDS", "ChaCha8", "GoalMdp", "PigoalEnv", "PigoalVectorEnv", "register_envs", "world_digest",
           "write_mdp"]
