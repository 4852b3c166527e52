"""The Python environments: pigoal's generator bit for bit, pigoal's episode semantics in
Gymnasium's API, and worlds written by ``write_mdp``. Plain unittest, numpy and gymnasium, on
the installed package (``python3 -m pip install ./python``, whose extension reads the world
files): ``python3 -m unittest discover -s python/tests``. Skipped where the package is not
installed, unless PIGOAL_REQUIRE_PYTHON=1 (then a failure)."""

import json
import os
import tempfile
import unittest
import warnings

import numpy as np

import gymnasium  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

try:
    from pigoal_env import WORLDS, ChaCha8, GoalMdp, PigoalEnv, PigoalVectorEnv, write_mdp  # noqa: E402
except ImportError:
    if os.environ.get("PIGOAL_REQUIRE_PYTHON") == "1":
        raise
    raise unittest.SkipTest("pigoal is not installed (python3 -m pip install ./python)") from None


class ChaCha8MatchesRandChacha(unittest.TestCase):
    # Printed by rand_chacha 0.10.0 and rand 0.10.5: ChaCha8Rng::seed_from_u64(7) with
    # set_stream(2), words 0..5 and 64..70 (after a refill); and random_range draws.
    def test_words_across_a_refill(self):
        rng = ChaCha8(7, stream=2)
        words = [rng.next_u32() for _ in range(70)]
        self.assertEqual(words[:5], [2521860105, 1289041580, 1298133744, 1621543079, 1946276320])
        self.assertEqual(words[64:70], [467398916, 2148451252, 2639828432, 3003690042, 2655652440, 506730780])

    def test_random_range(self):
        rng = ChaCha8(123)
        self.assertEqual([rng.below(1000) for _ in range(10)], [903, 853, 830, 167, 123, 335, 656, 733, 314, 347])
        self.assertEqual([rng.below(7) for _ in range(10)], [4, 3, 5, 5, 4, 5, 4, 1, 0, 0])
        with self.assertRaises(ValueError):
            rng.below(0)


def corridor(path, length=6, goal_states=((5,), (0,)), max_steps=8, **kwargs):
    """A corridor written by write_mdp: action 0 right, 1 left; observations are 1×1 images of
    the state index; goal 0 is the right end, goal 1 the left."""
    kwargs.setdefault("observations", np.arange(length, dtype=np.uint8).reshape(length, 1, 1))
    write_mdp(
        path,
        transitions=[[min(s + 1, length - 1), max(s - 1, 0)] for s in range(length)],
        goal_inputs=np.array([[1.0], [-1.0]], dtype=np.float32),
        goal_states=goal_states,
        max_steps=max_steps,
        goal_labels=["right end", "left end"],
        name="corridor",
        **kwargs,
    )


class EpisodeSemantics(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.path = os.path.join(self.dir.name, "corridor.npz")
        corridor(self.path)

    def tearDown(self):
        self.dir.cleanup()

    def test_reward_and_is_success_only_when_the_commanded_goal_is_reached_and_no_goal_ids(self):
        env = PigoalEnv(self.path)
        env.reset(seed=3)
        for _ in range(20):
            obs, info = env.reset()
            self.assertEqual(info, {})
            goal_state = 5 if obs["goal"][0] > 0 else 0
            self.assertNotEqual(int(obs["observation"][0, 0, 0]), goal_state, "starts are not goal states")
            action = 0 if goal_state == 5 else 1
            while True:
                obs, reward, terminated, truncated, info = env.step(action)
                at = int(obs["observation"][0, 0, 0])
                self.assertEqual(info, {"is_success": at == goal_state})
                self.assertEqual(reward, 1.0 if at == goal_state else 0.0)
                self.assertEqual(terminated, at == goal_state)
                if terminated or truncated:
                    break
            self.assertTrue(terminated)
            with self.assertRaisesRegex(RuntimeError, "call reset"):
                env.step(0)

    def test_truncation_after_t_steps_is_not_success(self):
        env = PigoalEnv(self.path)
        obs, _ = env.reset(seed=1)
        away = 1 if obs["goal"][0] > 0 else 0
        for step in range(1, 9):
            obs, reward, terminated, truncated, _ = env.step(away)
            self.assertEqual((reward, terminated), (0.0, False))
            self.assertEqual(truncated, step == 8)

    def test_gymnasium_checks_pass_and_the_spaces_hold_every_observation(self):
        env = PigoalEnv(self.path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env)
        obs, _ = env.reset(seed=0)
        self.assertEqual(obs["observation"].shape, (1, 1, 1), "a channel axis, as (C, H, W)")
        self.assertTrue(env.observation_space.contains(obs))
        self.assertEqual(env.observation_space["goal"], gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32))
        self.assertEqual(env.action_space, gymnasium.spaces.Discrete(2))

    def test_seeds_follow_gymnasium_none_is_random_and_a_seed_repeats(self):
        def starts(env, seed):
            first = env.reset(seed=seed)[0]
            return [first] + [env.reset()[0] for _ in range(30)]

        def key(observations):
            return [(int(o["observation"][0, 0, 0]), float(o["goal"][0])) for o in observations]

        self.assertEqual(key(starts(PigoalEnv(self.path), 5)), key(starts(PigoalEnv(self.path), 5)))
        unseeded = {tuple(key(starts(PigoalEnv(self.path), None))) for _ in range(4)}
        self.assertGreater(len(unseeded), 1, "unseeded environments draw their own seeds")

    def test_observations_are_copies_and_options_are_checked(self):
        env = PigoalEnv(self.path)
        obs, _ = env.reset(seed=2)
        before = int(obs["observation"][0, 0, 0])
        obs["observation"][...] = 99
        obs["goal"][...] = 7.0
        self.assertEqual(int(env.mdp.observations[before][0, 0]), before)
        self.assertIn(float(env.mdp.goal_inputs[0][0]), (1.0,))
        env.reset(options={})
        with self.assertRaisesRegex(ValueError, r"unknown reset options \['goal'\]"):
            env.reset(options={"goal": 0})

    def test_bad_actions_and_seeds_are_refused_as_gymnasium_does(self):
        env = PigoalEnv(self.path)
        env.reset(seed=0)
        for action, error in [("1", TypeError), (True, TypeError), (1.0, TypeError), (2, ValueError), (-1, ValueError)]:
            with self.subTest(action=action), self.assertRaises(error):
                env.step(action)
        env.step(np.int64(1))
        for seed, error in [(2**64, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError), ("7", TypeError)]:
            with self.subTest(seed=seed), self.assertRaises(error):
                env.reset(seed=seed)
        env.reset(seed=2**64 - 1)

    def test_vectorised_environments_reset_in_the_same_step_and_keep_the_final_observation(self):
        envs = PigoalVectorEnv(self.path, num_envs=3)
        self.assertIsInstance(envs, gymnasium.vector.VectorEnv)
        obs, _ = envs.reset(seed=11)
        self.assertEqual(obs["observation"].shape, (3, 1, 1, 1))
        ended = 0
        for _ in range(40):
            obs, rewards, terminated, truncated, info = envs.step(np.array([0, 1, 0]))
            self.assertTrue(envs.observation_space.contains(obs))
            for i in range(3):
                done = terminated[i] or truncated[i]
                self.assertEqual(bool(info.get("_final_obs", np.zeros(3, bool))[i]), done)
                if terminated[i]:
                    ended += 1
                    self.assertEqual(rewards[i], 1.0)
                    self.assertIn(int(info["final_obs"][i]["observation"][0, 0, 0]), (0, 5))
                # The ended episode's success is in final_info; the step's own, of the episodes
                # going on, in is_success (false there: a reached goal ends its episode).
                self.assertEqual(bool(info.get("final_info", {}).get("is_success", np.zeros(3, bool))[i]),
                                 bool(terminated[i]))
                self.assertEqual(bool(info.get("_is_success", np.zeros(3, bool))[i]), not done)
                self.assertFalse(bool(info.get("is_success", np.zeros(3, bool))[i]))
        self.assertGreater(ended, 0)

    def test_a_foreign_file_is_refused(self):
        bad = os.path.join(self.dir.name, "bad.npz")
        np.savez(bad, metadata=np.frombuffer(b'{"format": "other"}', dtype=np.uint8))
        with self.assertRaisesRegex(ValueError, "bad.npz: no array 'observations' .*, expected the arrays of a pigoal-mdp/1 file"):
            GoalMdp(bad)


class WritingAWorld(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.path = os.path.join(self.dir.name, "world.npz")

    def tearDown(self):
        self.dir.cleanup()

    def test_a_written_world_reads_back_as_written(self):
        corridor(self.path, goal_states=((4, 5), (0,)), held_out_goals=[1])
        mdp = GoalMdp(self.path)
        self.assertEqual((mdp.num_states, mdp.num_actions, mdp.max_steps), (6, 2, 8))
        self.assertEqual((list(mdp.train_goals), list(mdp.held_out_goals)), ([0], [1]))
        self.assertTrue(mdp.goal_holds(0, 4) and mdp.goal_holds(0, 5) and not mdp.goal_holds(0, 3))
        self.assertEqual(mdp.metadata["goal_labels"], ["right end", "left end"])
        self.assertEqual(int(mdp.transitions[5, 0]), 5)

    def test_a_world_of_vector_observations_steps_with_float_observations(self):
        observations = np.stack([np.arange(6, dtype=np.float32) / 5, 1 - np.arange(6, dtype=np.float32) / 5], 1)
        corridor(self.path, observations=observations)
        env = PigoalEnv(self.path)
        self.assertEqual(env.observation_space["observation"], gymnasium.spaces.Box(-1, 1, (2,), np.float32))
        observation, _ = env.reset(seed=3)
        state = int(round(observation["observation"][0] * 5))
        self.assertEqual(observation["observation"].tolist(), observations[state].tolist())
        moved, _, _, _, _ = env.step(0)
        self.assertEqual(moved["observation"].tolist(), observations[min(state + 1, 5)].tolist())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(PigoalEnv(self.path), skip_render_check=True)
        with self.assertRaisesRegex(ValueError, "draws image observations; this world's are vectors"):
            PigoalEnv(self.path, render_mode="rgb_array")
        bad = observations.copy()
        bad[2, 1] = np.nan
        with self.assertRaisesRegex(ValueError, "observations: vector observations must be finite"):
            corridor(self.path, observations=bad)

    def test_what_cannot_work_is_refused_naming_the_argument(self):
        cases = [
            (dict(goal_states=((5,),)), r"goal_states: 1 lists for 2 goals"),
            (dict(goal_states=((6,), (0,))), r"goal_states\[0\]: \[6\] must be a non-empty list of states in 0..5"),
            (dict(goal_states=((), (0,))), r"goal_states\[0\]"),
            (dict(goal_states=(range(6), (0,))), r"goal_states\[0\]: the goal holds in every state"),
            (dict(max_steps=0), r"max_steps: 0, not an int from 1 to 1000000"),
            (dict(max_steps=2.5), r"max_steps: 2.5, not an int from 1 to 1000000"),
            (dict(held_out_goals=[1, 1]), r"held_out_goals: goal 1 is listed twice"),
            (dict(held_out_goals=[0, 1]), r"held_out_goals: every goal is held out"),
            (dict(held_out_goals=[2]), r"held_out_goals: \[2\] must be goals in 0..1"),
        ]
        for kwargs, message in cases:
            with self.subTest(kwargs=kwargs), self.assertRaisesRegex(ValueError, message):
                corridor(self.path, **kwargs)
        with self.assertRaisesRegex(ValueError, r"transitions: next states must lie in 0..1"):
            write_mdp(self.path, np.zeros((2, 1, 1), np.uint8), [[0], [2]], np.zeros((1, 1), np.float32), [[0]], 5)
        with self.assertRaisesRegex(ValueError, r"observations: float64 \(2, 1, 1\), not uint8"):
            write_mdp(self.path, np.zeros((2, 1, 1)), [[0], [1]], np.zeros((1, 1), np.float32), [[0]], 5)
        with self.assertRaisesRegex(ValueError, r"goal_inputs: int64 \(1, 1\), not uint8 \[G, H, W\] or float32"):
            write_mdp(self.path, np.zeros((2, 1, 1), np.uint8), [[0], [1]], np.zeros((1, 1), np.int64), [[0]], 5)
        self.assertFalse(os.path.exists(self.path), "nothing is written for a world that cannot work")


class RegisteredIds(unittest.TestCase):
    def test_every_benchmark_and_preset_has_an_id_with_a_world_digest(self):
        for name in ("ObjectManipulation", "ObjectSearch", "EmbodiedQA"):
            for preset in ("paper", "small", "tiny"):
                env_id = f"pigoal/{name}-{preset}-v0"
                self.assertIn(env_id, gymnasium.registry)
                self.assertRegex(WORLDS[env_id], "^[0-9a-f]{64}$")

    def test_an_export_of_another_world_is_refused(self):
        with tempfile.TemporaryDirectory() as dir:
            path = os.path.join(dir, "corridor.npz")
            corridor(path)
            with self.assertRaisesRegex(ValueError, "holds corridor / file, not object-search / small"):
                gymnasium.make("pigoal/ObjectSearch-small-v0", path=path)


if __name__ == "__main__":
    unittest.main()
