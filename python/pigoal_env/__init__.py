"""pigoal's benchmarks from Python, numpy only: ``pigoal env export --out FILE.npz``, then
``PigoalEnv(FILE.npz)`` or ``VecEnv(FILE.npz, n, seed)``, with pigoal's episodes bit for bit."""

from .env import FORMAT, GoalMdp, PigoalEnv, VecEnv
from .rng import ChaCha8

__all__ = ["FORMAT", "ChaCha8", "GoalMdp", "PigoalEnv", "VecEnv"]
