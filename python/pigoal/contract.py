"""The environment contract, checked once when a model is made: what pigoal's agents may see of
a Gymnasium environment, and how its arrays are put in the form the learner takes.

Accepted:

- a ``gymnasium.Env``, or a ``gymnasium.vector.VectorEnv`` in any autoreset mode:
  ``SAME_STEP`` (the last observation of a finished episode is in ``info["final_obs"]``),
  ``NEXT_STEP`` (Gymnasium's default) or ``DISABLED``; in the last two the stepper resets the
  environments whose episode ended at once, by ``reset(options={"reset_mask": ended})``, so
  that every environment acts in every step (a ``NEXT_STEP`` env would otherwise spend the
  next step on its reset, its action ignored);
- ``Discrete`` actions;
- a ``Dict`` observation space with ``"observation"`` and ``"goal"``, each either a ``uint8`` image
  (``H×W`` grey, ``H×W×C`` or ``C×H×W`` with 1 to 4 channels: the convolutional torso, which
  reads every channel) or a flat ``float`` vector (joint angles, a position, a sentence
  embedding: the MLP torso);
- ``info["is_success"]`` true on the step that reaches the commanded goal.

That success is all the agent learns of the goal space: its goal states are the observations of
the steps where ``is_success`` was true. A success ends the agent's episode (the paper's Eq. 1:
reward 1 and a terminal state) even where the environment goes on; an episode that the
environment ends without success counts as cut off by time, as pigoal's own benchmarks have no
other end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as error:  # pragma: no cover - gymnasium is a dependency of the package
    raise ImportError("pigoal needs gymnasium (pip install gymnasium)") from error

ACCEPTED_INPUT = "a uint8 image (HxW grey, HxWxC or CxHxW with C from 1 to 4) or a flat float vector"
#: The most channels an image may have; a 3-D image's channels are its smaller outer axis.
MAX_CHANNELS = 4
ACCEPTED_OBSERVATION = f"a Dict space with 'observation' and 'goal', each {ACCEPTED_INPUT}"


@dataclass(frozen=True)
class Image:
    """An image of ``height × width`` and ``channels`` channels (1: grey), stored ``layout``
    (``"hw"``, ``"hwc"`` or ``"chw"``)."""

    height: int
    width: int
    layout: str
    channels: int = 1

    def rows(self, batch: np.ndarray) -> np.ndarray:
        """The learner's uint8 rows of a batch of images in this layout: ``N × H × W`` grey
        pixels, or ``N × H × W × C`` channels last."""
        batch = np.asarray(batch)
        if self.layout == "chw":
            batch = batch.transpose(0, 2, 3, 1)
        if self.channels == 1 and self.layout != "hw":
            batch = batch[..., 0]
        return np.ascontiguousarray(batch, dtype=np.uint8)

    def describe(self) -> dict:
        return {"kind": "image", "height": self.height, "width": self.width, "layout": self.layout,
                "channels": self.channels}


@dataclass(frozen=True)
class Vector:
    """A flat vector of ``dim`` floats."""

    dim: int

    def rows(self, batch: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(batch).reshape(len(batch), self.dim), dtype=np.float32)

    def describe(self) -> dict:
        return {"kind": "vector", "dim": self.dim}


@dataclass(frozen=True)
class Contract:
    """What a model knows of an environment: the forms of its observations and goals, its
    number of actions and of environments, and whether it is a vector environment."""

    observation: Image | Vector
    goal: Image | Vector
    num_actions: int
    num_envs: int
    vectorised: bool
    #: A vector env that resets within the step (``SAME_STEP``); else the stepper resets the
    #: ended environments itself.
    same_step: bool = True

    @staticmethod
    def native(form: Image | Vector) -> tuple:
        """An observation's or a goal's form as the learner's constructor takes it."""
        if isinstance(form, Image):
            return ("image", form.height, form.width, form.channels)
        return ("vector", form.dim, 0, 0)

    def describe(self) -> dict:
        return {"observation": self.observation.describe(), "goal": self.goal.describe(),
                "num_actions": self.num_actions}

    def same_spaces(self, other: "Contract") -> bool:
        return self.describe() == other.describe()


def check(env) -> Contract:
    """The contract of ``env``, or a ``ValueError`` naming the first violation and what is
    accepted."""
    vectorised = isinstance(env, gymnasium.vector.VectorEnv)
    if not vectorised and not isinstance(env, gymnasium.Env):
        raise ValueError(f"env is a {type(env).__name__}; accepted: a gymnasium.Env or a gymnasium.vector.VectorEnv")
    if vectorised:
        same_step = _autoreset_mode(env) == gymnasium.vector.AutoresetMode.SAME_STEP
        action_space, observation_space = env.single_action_space, env.single_observation_space
    else:
        action_space, observation_space = env.action_space, env.observation_space
    if not isinstance(action_space, spaces.Discrete):
        raise ValueError(f"the action space is {action_space}; accepted: Discrete")
    if action_space.start != 0:
        raise ValueError(f"the action space starts at {action_space.start}; accepted: Discrete(n) from 0")
    if not isinstance(observation_space, spaces.Dict):
        raise ValueError(f"the observation space is {observation_space}; accepted: {ACCEPTED_OBSERVATION}")
    missing = [key for key in ("observation", "goal") if key not in observation_space.spaces]
    if missing:
        raise ValueError(f"the observation space has no {missing[0]!r} (it has {sorted(observation_space.spaces)}); "
                         f"accepted: {ACCEPTED_OBSERVATION}")
    observation, goal = (_form(key, observation_space[key]) for key in ("observation", "goal"))
    return Contract(observation=observation, goal=goal, num_actions=int(action_space.n),
                    num_envs=int(env.num_envs) if vectorised else 1, vectorised=vectorised,
                    same_step=same_step if vectorised else True)


def _autoreset_mode(env):
    """The vector env's autoreset mode (its metadata's ``autoreset_mode``, ``NEXT_STEP`` where
    it says none, as Gymnasium's own vector envs default to)."""
    modes = gymnasium.vector.AutoresetMode
    mode = env.metadata.get("autoreset_mode", modes.NEXT_STEP)
    for known in modes:
        if mode == known or str(mode) == str(known):
            return known
    raise ValueError(f"the vector env's autoreset_mode is {mode!r}; accepted: "
                     f"{', '.join(str(m) for m in modes)}")


def _image(name: str, space) -> Image | None:
    if not isinstance(space, spaces.Box) or space.dtype != np.uint8:
        return None
    shape = space.shape
    if len(shape) == 2:
        return Image(shape[0], shape[1], "hw")
    if len(shape) == 3 and 1 <= shape[2] <= MAX_CHANNELS:
        return Image(shape[0], shape[1], "hwc", shape[2])
    if len(shape) == 3 and 1 <= shape[0] <= MAX_CHANNELS:
        return Image(shape[1], shape[2], "chw", shape[0])
    if len(shape) == 3:
        raise ValueError(f"the {name} space is {space}: neither axis at its ends holds 1 to {MAX_CHANNELS} "
                         f"channels; accepted: {ACCEPTED_INPUT}")
    return None


def _vector(space) -> Vector | None:
    if isinstance(space, spaces.Box) and np.issubdtype(space.dtype, np.floating) and len(space.shape) == 1:
        return Vector(int(space.shape[0]))
    return None


def _form(name: str, space) -> Image | Vector:
    form = _image(name, space) or _vector(space)
    if form is None:
        raise ValueError(f"the {name} space is {space}; accepted: {ACCEPTED_INPUT}")
    return form
