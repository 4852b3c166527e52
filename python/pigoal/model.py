"""The models: one class per method (``PIGoal``, ``DQN``, ``RAD``, ``CURL``, ``VAE``, ``IB``) and
``make(name, env)`` for every method of the registry, with the calls Stable-Baselines3 users know
(``learn``, ``predict``, ``save``, ``load``). The environment steps here in Python; the agent acts,
records and learns in Rust (``pigoal._native``), with the GIL released while it computes.

Hyper-parameters are keyword arguments under the command line's names and with its defaults
(``pigoal train --set KEY=VALUE``; ``pigoal.defaults()`` lists them).
"""

from __future__ import annotations

import json
import sys
import time
from collections import deque

import numpy as np

from . import _native
from .contract import Contract, Image, Vector, check
from .stepping import Stepper

#: The format of the Python side's record in a saved model.
RECORD = "pigoal-python-record/1"


class Model:
    """An agent of one method, learning on one Gymnasium environment (or a vector of them)."""

    #: The registry name of the class's method; ``make`` builds a model of any other.
    method = "pi-goal"

    def __init__(self, env, seed: int = 0, learning_rate: float | None = None, beta: float | None = None,
                 tensorboard_log: str | None = None, verbose: int = 1, log_interval: int = 1_000, **config):
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed < 2**64:
            raise ValueError(f"seed = {seed!r}; accepted: an int from 0 to 2**64 - 1")
        self.contract = check(env)
        self.env = env
        self.seed = int(seed)
        self.tensorboard_log = tensorboard_log
        self.verbose = verbose
        self.log_interval = _positive("log_interval", log_interval)
        settings = dict(config)
        for key, value in (("learning_rate", learning_rate), ("beta", beta)):
            if value is not None:
                settings[key] = value
        if "num_envs" in settings:
            raise ValueError("num_envs is the environment's (a VectorEnv's num_envs); accepted: leave it out")
        self._learner = _native.Learner(self.method, Contract.native(self.contract.observation),
                                        Contract.native(self.contract.goal), self.contract.num_actions,
                                        self.contract.num_envs, self.seed, 0, settings,
                                        f"pigoal.{type(self).__name__}", self._record())
        self._stepper = Stepper(env, self.contract)
        self._started = False
        self._interrupted = False
        self._recent = deque(maxlen=100)
        self._episodes = 0
        self._log = None

    # -- learning ---------------------------------------------------------------------------------

    @property
    def num_timesteps(self) -> int:
        """Environment steps learned from so far, over every environment (as SB3 counts them)."""
        return self._learner.env_steps

    def learn(self, total_timesteps: int, callback=None, log_interval: int | None = None,
              progress_bar: bool = False):
        """Learns for ``total_timesteps`` more environment steps (each step of each environment
        counts). ``callback(locals_, globals_)``, where given, is called after every step and
        stops learning by returning ``False``; ``log_interval`` (env steps) sets how often the
        recent success rate is printed (``verbose >= 1``) and logged (``tensorboard_log``).
        Returns the model."""
        total = _positive("total_timesteps", total_timesteps)
        interval = self.log_interval if log_interval is None else _positive("log_interval", log_interval)
        if self.env is None:
            raise ValueError("this model has no environment to learn on; accepted: "
                             f"{type(self).__name__}.load(path, env=ENV)")
        learner = self._learner
        learner.set_total_steps(learner.env_steps + total)
        if not self._started:
            # The model's seed at the first reset; after an interrupted learn(), the
            # environment's generator goes on.
            observations, goals = self._stepper.reset(None if self._interrupted else self.seed)
            learner.begin(observations, goals)
            self._started = True
        else:
            observations, goals = self._stepper.current()
        if self.tensorboard_log is not None and self._log is None:
            self._log = _native.EventLog(self.tensorboard_log, learner.env_steps)
        end = learner.env_steps + total
        next_log = learner.env_steps + interval
        started, started_steps = time.perf_counter(), learner.env_steps
        losses = None
        try:
            while learner.env_steps < end:
                actions = learner.act(observations, goals)
                step = self._stepper.step(actions)
                stats = learner.observe(step.observations, step.final_observations, step.goals, step.reached,
                                        step.truncated)
                losses = stats or losses
                self._count_episodes(step)
                observations, goals = step.observations, step.goals
                if learner.env_steps >= next_log:
                    self._report(losses, (learner.env_steps - started_steps) / (time.perf_counter() - started))
                    next_log += interval
                if progress_bar:
                    _progress(learner.env_steps - (end - total), total)
                if callback is not None and callback(locals(), globals()) is False:
                    break
        except KeyboardInterrupt:
            # Ctrl-C reaches Python between two calls into the learner, each of which is whole,
            # but it may have stopped the environment mid-step: the next learn() starts every
            # environment's episode afresh, and what was learned stays learned.
            self._started = False
            self._interrupted = True
            raise
        if progress_bar:
            print(file=sys.stderr)
        return self

    def _count_episodes(self, step) -> None:
        for reached, truncated in zip(step.reached, step.truncated):
            if reached or truncated:
                self._recent.append(1.0 if reached else 0.0)
                self._episodes += 1

    def _report(self, losses, steps_per_second: float) -> None:
        rate = float(np.mean(self._recent)) if self._recent else 0.0
        step = self._learner.env_steps
        if self.verbose >= 1:
            shown = "" if losses is None else " " + " ".join(f"{k} {v:.4g}" for k, v in losses.items())
            print(f"step {step}: success {rate:.3f} over the last {len(self._recent)} of {self._episodes} episodes,"
                  f" ε {self._learner.exploration_rate:.3f}, {steps_per_second:.0f} steps/s{shown}", flush=True)
        if self._log is not None:
            scalars = [("charts/episodic_return", rate), ("charts/epsilon", self._learner.exploration_rate),
                       ("charts/SPS", steps_per_second)]
            for name, value in (losses or {}).items():
                tag = {"td": "losses/td_loss", "q_mean": "losses/q_values"}.get(name, f"losses/{name}")
                scalars.append((tag, float(value)))
            self._log.scalars(step, scalars)

    # -- acting -----------------------------------------------------------------------------------

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The greedy action for one observation (a dict with ``"observation"`` and ``"goal"``),
        or an array of actions for a batch of them; returns ``(action, None)``, as SB3 does.
        ``deterministic=False`` is refused: pigoal's agents explore only while they learn."""
        if not deterministic:
            raise ValueError("deterministic=False: pigoal's agents explore only in learn(); accepted: "
                             "deterministic=True")
        single = _is_single(observation, self.contract)
        batch = {key: np.asarray(value)[None] for key, value in observation.items()} if single else observation
        try:
            observations = self.contract.observation.rows(batch["observation"])
            goals = self.contract.goal.rows(batch["goal"])
        except (KeyError, TypeError) as error:
            raise ValueError(f"observation is {type(observation).__name__}; accepted: a dict with 'observation' "
                             "and 'goal' (one, or a batch of them)") from error
        actions = self._learner.greedy(observations, goals)
        return (int(actions[0]) if single else actions), None

    # -- saving -----------------------------------------------------------------------------------

    def save(self, path) -> None:
        """Saves the model at ``path`` (exactly that path): every network, Adam's moments, the
        replay memory and the generators, so that ``load`` continues as if it had not stopped."""
        self._learner.save(str(path))

    @classmethod
    def load(cls, path, env=None, **overrides):
        """The model saved at ``path``; with ``env``, it can go on learning there (its spaces must be
        those it was saved with)."""
        learner = _native.Learner.load(str(path))
        record = json.loads(learner.python or "{}")
        if record.get("format") != RECORD:
            raise ValueError(f"{path}: not a model saved from Python (accepted: files of Model.save)")
        if cls is not Model and cls.method != learner.method:
            raise ValueError(f"{path} is a {learner.method} model; accepted: pigoal.load or "
                             f"{_class_name(learner.method)}.load")
        model = object.__new__(_class_of(learner.method) if cls is Model else cls)
        model._restore(learner, record, env, overrides)
        return model

    def _restore(self, learner, record, env, overrides) -> None:
        self._learner = learner
        self.seed = learner.seed
        self.tensorboard_log = overrides.get("tensorboard_log")
        self.verbose = overrides.get("verbose", 1)
        self.log_interval = _positive("log_interval", overrides.get("log_interval", record["log_interval"]))
        saved = _contract_of(record)
        self.contract = saved
        self.env = env
        if env is not None:
            contract = check(env)
            if not contract.same_spaces(saved) or contract.num_envs != saved.num_envs:
                raise ValueError(f"the env's spaces are {contract.describe()} for {contract.num_envs} environments; "
                                 f"accepted: those the model was saved with, {saved.describe()} for "
                                 f"{saved.num_envs}")
            self.contract = contract
            self._stepper = Stepper(env, contract)
        self._started = False
        self._interrupted = False
        self._recent = deque(maxlen=100)
        self._episodes = 0
        self._log = None

    def _record(self) -> str:
        return json.dumps({"format": RECORD, **self.contract.describe(), "num_envs": self.contract.num_envs,
                           "log_interval": self.log_interval})

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(method={self.method!r}, seed={self.seed}, "
                f"num_timesteps={self.num_timesteps})")


def _contract_of(record: dict) -> Contract:
    def form(entry):
        if entry["kind"] == "image":
            return Image(entry["height"], entry["width"], entry["layout"], entry.get("channels", 1))
        return Vector(entry["dim"])
    return Contract(observation=form(record["observation"]), goal=form(record["goal"]),
                    num_actions=record["num_actions"], num_envs=record["num_envs"], vectorised=record["num_envs"] > 1)


def _is_single(observation, contract: Contract) -> bool:
    if not isinstance(observation, dict) or "observation" not in observation:
        raise ValueError(f"observation is {type(observation).__name__}; accepted: a dict with 'observation' and "
                         "'goal' (one, or a batch of them)")
    dims = np.ndim(observation["observation"])
    form = contract.observation
    one = 1 if isinstance(form, Vector) else 2 if form.layout == "hw" else 3
    if dims not in (one, one + 1):
        raise ValueError(f"observation['observation'] has {dims} dimensions; accepted: {one} (one) or "
                         f"{one + 1} (a batch)")
    return dims == one


def _positive(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} = {value!r}; accepted: a positive int")
    return int(value)


def _progress(done: int, total: int) -> None:
    width = 30
    filled = width * min(done, total) // total
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="", file=sys.stderr, flush=True)


class PIGoal(Model):
    """PI-Goal: goal representations learned with a predictive information bottleneck, updated as
    Algorithm 1 states (ψ, then φ, then the policy)."""

    method = "pi-goal"


class DQN(Model):
    """DQN on the raw goal input (the paper's baseline without a representation objective)."""

    method = "dqn"


class RAD(Model):
    """DQN with RAD's random shifts of image goals."""

    method = "rad"


class CURL(Model):
    """DQN with CURL's contrastive goal representation."""

    method = "curl"


class VAE(Model):
    """DQN with a VAE's goal representation."""

    method = "vae"


class IB(Model):
    """DQN with a variational information bottleneck on the goal representation."""

    method = "ib"


_CLASSES = {cls.method: cls for cls in (PIGoal, DQN, RAD, CURL, VAE, IB)}


def _class_name(method: str) -> str:
    return f"pigoal.{_CLASSES[method].__name__}" if method in _CLASSES else f"pigoal.make({method!r}, env)"


def _class_of(method: str):
    if method in _CLASSES:
        return _CLASSES[method]
    return type(f"Model[{method}]", (Model,), {"method": method})


def make(name: str, env, **kwargs) -> Model:
    """A model of the method ``name`` (any of ``pigoal.METHODS``, e.g. ``"pi-goal-shared"``)."""
    if name not in _native.methods():
        raise ValueError(f"unknown method {name!r} (accepted: {', '.join(_native.methods())})")
    return _class_of(name)(env, **kwargs)


def load(path, env=None, **overrides) -> Model:
    """The model saved at ``path``, of whichever method it is."""
    return Model.load(path, env=env, **overrides)
