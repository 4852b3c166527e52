"""The Python API of the installed ``pigoal`` package (``python3 -m pip install ./python``): the
environment contract, learning on a Gymnasium environment of the user's own, determinism, saving
and loading, vector environments and evaluation. Skipped where the package is not installed,
unless PIGOAL_REQUIRE_PYTHON=1 (then a failure)."""

import importlib
import os
import sys
import tempfile
import unittest

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.abspath(os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(SOURCE, "examples"))

import gymnasium  # noqa: E402
from gymnasium import spaces  # noqa: E402
from lit_room import GOAL_CELLS, LitRoom, render  # noqa: E402


def installed_pigoal():
    """The installed package, not the source folder (which has no extension module) that the
    environment tests put on the path."""
    saved = list(sys.path)
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != SOURCE]
    sys.modules.pop("pigoal", None)
    try:
        return importlib.import_module("pigoal")
    except ImportError:
        if os.environ.get("PIGOAL_REQUIRE_PYTHON") == "1":
            raise
        return None
    finally:
        sys.path[:] = saved


pigoal = installed_pigoal()
needs_pigoal = unittest.skipIf(pigoal is None, "pigoal is not installed (python3 -m pip install ./python)")


def corner_states(vector_goal=False):
    """Every position with every goal, as a batch for predict."""
    observations, goals = [], []
    for goal in GOAL_CELLS:
        for row in range(6):
            for col in range(6):
                observations.append(render(row, col))
                goals.append(np.array(goal, np.float32) / 5 if vector_goal else render(*goal))
    return {"observation": np.stack(observations), "goal": np.stack(goals)}


@needs_pigoal
class TheContractIsCheckedAtConstruction(unittest.TestCase):
    def refused(self, env, *words, **kwargs):
        with self.assertRaises(ValueError) as caught:
            pigoal.PIGoal(env, **kwargs)
        for word in words:
            self.assertIn(word, str(caught.exception))

    def test_each_violation_names_what_is_accepted(self):
        class Changed(LitRoom):
            def __init__(self, **spaces_):
                super().__init__()
                for name, space in spaces_.items():
                    setattr(self, name, space)

        image = spaces.Box(0, 255, (36, 36), np.uint8)
        self.refused(Changed(action_space=spaces.Box(-1, 1, (2,))), "action space", "Discrete")
        self.refused(Changed(observation_space=image), "observation space", "Dict")
        self.refused(Changed(observation_space=spaces.Dict({"observation": image})), "'goal'", "accepted")
        wide = spaces.Dict({"observation": spaces.Box(0, 255, (36, 36, 5), np.uint8), "goal": image})
        self.refused(Changed(observation_space=wide), "1 to 4 channels", "HxWxC or CxHxW")
        grid = spaces.Dict({"observation": spaces.Box(0, 1, (4, 4), np.float32), "goal": image})
        self.refused(Changed(observation_space=grid), "observation space", "or a flat float vector")
        text = spaces.Dict({"observation": image, "goal": spaces.Text(8)})
        self.refused(Changed(observation_space=text), "goal space", "or a flat float vector")
        small = spaces.Dict({"observation": spaces.Box(0, 255, (20, 20), np.uint8), "goal": image})
        self.refused(Changed(observation_space=small), "20x20", "at least 36x36")
        self.refused(object(), "gymnasium.Env")

    def test_colour_images_reach_the_learner_channels_last_whatever_their_layout(self):
        from pigoal.contract import Image
        hwc = np.arange(2 * 4 * 5 * 3, dtype=np.uint8).reshape(2, 4, 5, 3)
        rows = Image(4, 5, "hwc", 3).rows(hwc)
        self.assertEqual(rows.shape, (2, 4, 5, 3))
        self.assertEqual(Image(4, 5, "chw", 3).rows(hwc.transpose(0, 3, 1, 2)).tolist(), rows.tolist())
        self.assertEqual(Image(4, 5, "hwc", 1).rows(hwc[..., :1]).shape, (2, 4, 5))

    def test_a_vector_env_of_an_unknown_autoreset_mode_is_refused(self):
        envs = gymnasium.vector.SyncVectorEnv([LitRoom, LitRoom])
        envs.metadata = {**envs.metadata, "autoreset_mode": "sometimes"}
        self.refused(envs, "autoreset_mode is 'sometimes'", "NEXT_STEP")

    def test_hyper_parameters_keep_the_command_lines_names_and_checks(self):
        self.refused(LitRoom(), "unknown key 'learning_rat'", "learning_rate", learning_rat=1e-3)
        self.refused(LitRoom(), "batch_size", batch_size="many")
        self.refused(LitRoom(), "num_envs", num_envs=4)
        self.refused(LitRoom(), "seed", seed=-1)
        self.assertEqual(pigoal.defaults()["learning_rate"], 3e-4)
        self.assertIn("pi-goal-shared", pigoal.METHODS)
        with self.assertRaises(ValueError) as caught:
            pigoal.make("sac", LitRoom())
        self.assertIn("accepted: pi-goal, dqn", str(caught.exception))


class PointOnALine(gymnasium.Env):
    """An environment of one's own, written here as a user would: a point on a line of 11 cells,
    moved left or right; it sees its position and the target's as one float each, and succeeds
    on the target, one of four, within 12 moves."""

    TARGETS = (0, 3, 7, 10)

    def __init__(self):
        place = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Dict({"observation": place, "goal": place})
        self.action_space = spaces.Discrete(2)

    def _observation(self):
        return {"observation": np.array([self.position / 10], np.float32),
                "goal": np.array([self.target / 10], np.float32)}

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.target = int(self.np_random.choice(self.TARGETS))
        self.position = self.target
        while self.position == self.target:
            self.position = int(self.np_random.integers(11))
        self.steps = 0
        return self._observation(), {}

    def step(self, action):
        self.position = min(max(self.position + (1 if int(action) == 1 else -1), 0), 10)
        self.steps += 1
        success = self.position == self.target
        return self._observation(), float(success), success, self.steps >= 12, {"is_success": success}


def random_success(env, episodes, seed):
    """The success rate of uniformly random actions on ``env``."""
    rng, successes = np.random.default_rng(seed), 0
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        while True:
            _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
            if terminated or truncated:
                successes += bool(info["is_success"])
                break
    return successes / episodes


@needs_pigoal
class PIGoalLearnsOnAGymnasiumEnvironment(unittest.TestCase):
    """Success against a bar on the user's own environment: a random policy reaches its corner
    within 20 moves in about one episode of six."""

    BAR = 0.7
    STEPS = 6_000

    def learned(self, cls, **forms):
        return cls(LitRoom(**forms), seed=0, verbose=0).learn(self.STEPS)

    def test_pi_goal_with_image_goals(self):
        model = self.learned(pigoal.PIGoal)
        self.assertEqual(model.num_timesteps, self.STEPS)
        self.assertGreaterEqual(pigoal.evaluate(model, LitRoom(), n_episodes=100, seed=1), self.BAR)

    def test_dqn_with_vector_goals(self):
        model = self.learned(pigoal.DQN, vector_goal=True)
        rate = pigoal.evaluate(model, LitRoom(vector_goal=True), n_episodes=100, seed=1)
        self.assertGreaterEqual(rate, self.BAR)

    def test_pi_goal_on_an_environment_of_vector_observations_written_here(self):
        model = pigoal.PIGoal(PointOnALine(), seed=0, verbose=0).learn(4_000)
        greedy = pigoal.evaluate(model, PointOnALine(), n_episodes=200, seed=1)
        random = random_success(PointOnALine(), 200, seed=1)
        self.assertGreaterEqual(greedy, random + 0.3, f"greedy {greedy:.3f}, random {random:.3f}")

    def test_pi_goal_with_colour_images(self):
        model = self.learned(pigoal.PIGoal, colour=True)
        self.assertEqual(model.contract.observation.channels, 3)
        self.assertGreaterEqual(pigoal.evaluate(model, LitRoom(colour=True), n_episodes=100, seed=1), self.BAR)

    def test_pi_goal_with_vector_observations_and_vector_goals(self):
        forms = {"vector_observation": True, "vector_goal": True}
        model = self.learned(pigoal.PIGoal, **forms)
        rate = pigoal.evaluate(model, LitRoom(**forms), n_episodes=100, seed=1)
        self.assertGreaterEqual(rate, self.BAR)
        one = model.predict({"observation": np.array([0.0, 0.2], np.float32), "goal": np.zeros(2, np.float32)})
        self.assertIn(int(one[0]), range(4))


@needs_pigoal
class ModelsAreDeterministicAndSaveWhole(unittest.TestCase):
    def losses(self, seed, steps=400):
        seen = []

        def record(locals_, globals_):
            if locals_["stats"] is not None:
                seen.append(dict(locals_["stats"]))
            return True

        env = LitRoom()
        model = pigoal.DQN(env, seed=seed, verbose=0, learning_starts=100)
        model.learn(steps, callback=record)
        return model, seen

    def test_the_same_seed_learns_the_same_losses(self):
        _, first = self.losses(3)
        _, again = self.losses(3)
        _, other = self.losses(4)
        self.assertGreater(len(first), 100)
        self.assertEqual(first, again)
        self.assertNotEqual(first, other)

    def test_a_loaded_model_acts_as_the_saved_one_and_learns_on(self):
        model, _ = self.losses(5)
        states = corner_states()
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "model.pigoal")
            model.save(path)
            loaded = pigoal.load(path, env=LitRoom())
            self.assertIsInstance(loaded, pigoal.DQN)
            self.assertEqual(loaded.num_timesteps, model.num_timesteps)
            np.testing.assert_array_equal(loaded.predict(states)[0], model.predict(states)[0])
            loaded.learn(100)
            self.assertEqual(loaded.num_timesteps, model.num_timesteps + 100)
            with self.assertRaises(ValueError) as caught:
                pigoal.PIGoal.load(path)
            self.assertIn("is a dqn model", str(caught.exception))
            with self.assertRaises(ValueError) as caught:
                pigoal.load(path, env=LitRoom(vector_goal=True))
            self.assertIn("accepted: those the model was saved with", str(caught.exception))
            with open(path, "r+b") as file:
                file.seek(200)
                file.write(b"\xff" * 8)
            with self.assertRaises(ValueError):
                pigoal.load(path)
        with self.assertRaises(OSError):
            pigoal.load(os.path.join(folder, "absent.pigoal"))

    def test_predict_takes_one_observation_or_a_batch(self):
        model = pigoal.PIGoal(LitRoom(), verbose=0)
        states = corner_states()
        actions, state = model.predict(states)
        self.assertEqual((actions.shape, state), ((len(GOAL_CELLS) * 36,), None))
        one = {key: value[7] for key, value in states.items()}
        self.assertEqual(model.predict(one)[0], actions[7])
        with self.assertRaises(ValueError):
            model.predict(one, deterministic=False)


class LitRoomGoalEnv(gymnasium.Env):
    """The lit room as Gymnasium-Robotics writes a ``GoalEnv``: the goal cell's coordinates as
    ``desired_goal``, the agent's as ``achieved_goal``, ``compute_reward`` and ``is_success``."""

    def __init__(self):
        self.room = LitRoom(vector_goal=True)
        coordinates = spaces.Box(0.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict({"observation": self.room.observation_space["observation"],
                                              "achieved_goal": coordinates, "desired_goal": coordinates})
        self.action_space = self.room.action_space

    def _goal_observation(self, observation):
        achieved = np.array(self.room.position, np.float32) / 5
        return {"observation": observation["observation"], "achieved_goal": achieved,
                "desired_goal": observation["goal"]}

    def compute_reward(self, achieved_goal, desired_goal, info):
        return -(np.abs(achieved_goal - desired_goal).sum(axis=-1) > 0).astype(np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        observation, info = self.room.reset(seed=seed)
        return self._goal_observation(observation), info

    def step(self, action):
        observation, _, terminated, truncated, info = self.room.step(action)
        observation = self._goal_observation(observation)
        reward = float(self.compute_reward(observation["achieved_goal"], observation["desired_goal"], info))
        return observation, reward, terminated, truncated, info


@needs_pigoal
class GoalEnvsGoInThroughTheAdapter(unittest.TestCase):
    def test_the_adapter_drops_the_achieved_goal_and_the_agent_learns_from_is_success(self):
        env = pigoal.wrappers.GoalEnvAdapter(LitRoomGoalEnv())
        self.assertEqual(sorted(env.observation_space.spaces), ["goal", "observation"])
        observation, _ = env.reset(seed=0)
        self.assertEqual(sorted(observation), ["goal", "observation"])
        model = pigoal.DQN(env, seed=0, verbose=0).learn(PIGoalLearnsOnAGymnasiumEnvironment.STEPS)
        rate = pigoal.evaluate(model, pigoal.wrappers.GoalEnvAdapter(LitRoomGoalEnv()), n_episodes=100, seed=1)
        self.assertGreaterEqual(rate, PIGoalLearnsOnAGymnasiumEnvironment.BAR)

    def test_an_env_without_a_goal_envs_keys_is_refused(self):
        with self.assertRaises(ValueError) as caught:
            pigoal.wrappers.GoalEnvAdapter(LitRoom())
        self.assertIn("accepted: a GoalEnv's Dict of observation, achieved_goal, desired_goal", str(caught.exception))


class InterruptedRoom(LitRoom):
    """The lit room, whose ``step`` is interrupted (as by Ctrl-C) on its 150th call."""

    calls = 0

    def step(self, action):
        InterruptedRoom.calls += 1
        if InterruptedRoom.calls == 150:
            raise KeyboardInterrupt
        return super().step(action)


@needs_pigoal
class CtrlCDuringLearn(unittest.TestCase):
    def test_it_raises_keyboard_interrupt_and_leaves_the_model_usable(self):
        model = pigoal.DQN(InterruptedRoom(), seed=0, verbose=0, learning_starts=100)
        with self.assertRaises(KeyboardInterrupt):
            model.learn(400)
        self.assertEqual(model.num_timesteps, 149)
        model.learn(200)
        self.assertEqual(model.num_timesteps, 349)
        actions, _ = model.predict(corner_states())
        self.assertEqual(actions.shape, (len(GOAL_CELLS) * 36,))


@needs_pigoal
class VectorEnvironments(unittest.TestCase):
    def test_a_same_step_vector_env_learns_and_evaluates(self):
        def envs():
            return gymnasium.vector.SyncVectorEnv(
                [LitRoom] * 4, autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP)

        model = pigoal.RAD(envs(), seed=0, verbose=0, learning_starts=200)
        model.learn(800)
        self.assertEqual(model.num_timesteps, 800)
        rate = pigoal.evaluate(model, envs(), n_episodes=20, seed=2)
        self.assertTrue(0.0 <= rate <= 1.0)
        self.assertEqual(pigoal.evaluate(model, LitRoom(), n_episodes=5, seed=2) * 5 % 1, 0)
        with self.assertRaises(ValueError):
            pigoal.evaluate(model, LitRoom(), n_episodes=0)

    def test_every_autoreset_mode_learns_exactly_what_same_step_learns(self):
        """NEXT_STEP (Gymnasium's default) and DISABLED envs are reset by the stepper as soon as
        an episode ends, so each sub-environment sees the same episodes, and the model learns
        the same losses, bit for bit, as in SAME_STEP."""
        def losses(mode):
            seen = []

            def record(locals_, globals_):
                if locals_["stats"] is not None:
                    seen.append(dict(locals_["stats"]))
                return True

            envs = gymnasium.vector.SyncVectorEnv([LitRoom] * 3, autoreset_mode=mode)
            model = pigoal.DQN(envs, seed=5, verbose=0, learning_starts=100)
            model.learn(600, callback=record)
            rate = pigoal.evaluate(model, gymnasium.vector.SyncVectorEnv([LitRoom] * 3, autoreset_mode=mode),
                                   n_episodes=30, seed=4)
            return seen, model._episodes, rate

        modes = gymnasium.vector.AutoresetMode
        same_step = losses(modes.SAME_STEP)
        self.assertGreater(len(same_step[0]), 100)
        self.assertGreater(same_step[1], 20, "many episodes ended, so resets were exercised")
        self.assertEqual(losses(modes.NEXT_STEP), same_step)
        self.assertEqual(losses(modes.DISABLED), same_step)


if __name__ == "__main__":
    unittest.main()
