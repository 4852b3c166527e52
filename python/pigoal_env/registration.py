"""Gymnasium ids of pigoal's built-in worlds: ``pigoal/ObjectManipulation-small-v0``,
``pigoal/ObjectSearch-small-v0``, ``pigoal/EmbodiedQA-small-v0`` and so on for every preset.

``gymnasium.make(ID, path=FILE)`` opens an export that ``pigoal env export --env E --preset P
--out FILE`` wrote; without ``path`` it runs that command itself (the ``pigoal`` on ``PATH``, or
the one ``$PIGOAL`` names) into ``~/.cache/pigoal`` once. Either way the world must be the one
the id's version names: its digest (``world_digest``) is recorded in ``WORLDS``, and a changed
world of a preset gets a new version there, so results under one id always mean one world.
"""

import hashlib
import os
import subprocess

import numpy as np

from .mdp import GoalMdp

BENCHMARKS = {"ObjectManipulation": "object-manipulation", "ObjectSearch": "object-search", "EmbodiedQA": "embodied-qa"}
PRESETS = ("paper", "small", "tiny")

# The world of every id: the SHA-256 of its arrays (world_digest). A change of a preset's world
# bumps its version here; crates/pigoal/tests/python_env.rs checks every entry against pigoal.
WORLDS = {
    "pigoal/ObjectManipulation-paper-v0":
        "6e8ae9eaad7173a8b34cc6dc6a5d31b5b8a8680ba710b57ff398a084bdfa411a",
    "pigoal/ObjectManipulation-small-v0":
        "1351f1d4256c0ab4110105d8b133d7ec5f9cfbeccacda8d8f61ffcda5fcfe9a7",
    "pigoal/ObjectManipulation-tiny-v0":
        "37fbc7697af22802fd3592753a06f99c30e2e2b3983870bf272b3db6be394565",
    "pigoal/ObjectSearch-paper-v0":
        "9fa9fed892f36a010f61cc236a6e1efa4912993b7f556ae4cd2df35b28f97bb0",
    "pigoal/ObjectSearch-small-v0":
        "f7ba7e15374c7602b306b23f9c3bf6999f43733bd3ea305439da92cbc011966f",
    "pigoal/ObjectSearch-tiny-v0":
        "41f523ce23f08088637dcfe3325e9b170188724705d407cf0df5f42e0d2924e2",
    "pigoal/EmbodiedQA-paper-v0":
        "b56f8617a08d2d70eb085518aeefc26beccdeffeece5e1c5d98775a0393253d5",
    "pigoal/EmbodiedQA-small-v0":
        "e0cb773177e35902538f14b2237ff89564a56990097526d4955ae2d017a063d6",
    "pigoal/EmbodiedQA-tiny-v0":
        "ec5765b4da9c71dd57ae870397ce6dad3782a27f50dc31d8861a16908f5610e4",
}

# Vector goals (sentence embeddings) are hashed at this many decimals, so that the last bits of
# a float, which another CPU's kernels may round differently, do not change a world's digest.
VECTOR_DECIMALS = 5


def world_digest(mdp):
    """SHA-256 of a world's arrays: what an agent can meet in it, not who wrote the file."""
    digest = hashlib.sha256()
    for name in ("observations", "transitions", "goal_inputs", "goal_state_offsets", "goal_states",
                 "train_goals", "held_out_goals", "max_steps", "layout_seed"):
        array = mdp.arrays[name]
        if array.dtype == np.float32:
            array = np.round(array.astype(np.float64), VECTOR_DECIMALS)
        digest.update(f"{name} {array.dtype} {array.shape}\n".encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _export(env, preset):
    """The export of a built-in preset, written once into the cache by ``pigoal env export``."""
    cache = os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "pigoal")
    path = os.path.join(cache, f"{env}-{preset}.npz")
    if not os.path.exists(path):
        os.makedirs(cache, exist_ok=True)
        pigoal = os.environ.get("PIGOAL", "pigoal")
        partial = path + ".partial.npz"
        try:
            subprocess.run([pigoal, "env", "export", "--env", env, "--preset", preset, "--out", partial],
                           check=True, capture_output=True, text=True)
        except FileNotFoundError:
            raise FileNotFoundError(
                f"{pigoal} not found: give gymnasium.make a path=FILE from `pigoal env export`, "
                "or put pigoal on PATH (or name it in $PIGOAL)") from None
        except subprocess.CalledProcessError as error:
            raise RuntimeError(f"`pigoal env export --env {env} --preset {preset}` failed: {error.stderr.strip()}") from None
        os.replace(partial, path)
    return path


def make(env_id, env, preset, path=None, **kwargs):
    """The entry point of every id: the world of ``path`` (or of the cached export), checked
    against the id's digest, as a ``PigoalEnv`` (``kwargs`` go to it)."""
    from .env import PigoalEnv

    mdp = GoalMdp(path if path is not None else _export(env, preset))
    found = (mdp.metadata.get("env"), mdp.metadata.get("preset"))
    if found != (env, preset):
        raise ValueError(f"{path} holds {found[0]} / {found[1]}, not {env} / {preset} ({env_id})")
    expected, digest = WORLDS[env_id], world_digest(mdp)
    if digest != expected:
        raise ValueError(
            f"{path or 'the export'} is not the world of {env_id} (digest {digest[:12]}…, expected "
            f"{expected[:12]}…): a pigoal whose {env} / {preset} world differs, or an export with --set overrides")
    return PigoalEnv(mdp, **kwargs)


def register_envs():
    """Registers every id with Gymnasium (importing ``pigoal_env`` does it)."""
    import gymnasium

    for name, env in BENCHMARKS.items():
        for preset in PRESETS:
            for env_id in (i for i in WORLDS if i.startswith(f"pigoal/{name}-{preset}-v")):
                if env_id not in gymnasium.registry:
                    gymnasium.register(
                        env_id,
                        entry_point="pigoal_env.registration:make",
                        kwargs={"env_id": env_id, "env": env, "preset": preset},
                    )
