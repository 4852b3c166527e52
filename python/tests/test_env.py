"""The Python environments: pigoal's generator bit for bit, and pigoal's episode semantics.
Plain unittest and numpy: ``python3 -m unittest discover -s python/tests``."""

import json
import os
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from pigoal_env import ChaCha8, GoalMdp, PigoalEnv, VecEnv  # noqa: E402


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


def corridor(path, length=6, goal_states=((5,), (0,)), max_steps=8):
    """A corridor: action 0 right, 1 left; observations are 1×1 images of the state index."""
    offsets = np.cumsum([0] + [len(g) for g in goal_states]).astype(np.uint64)
    metadata = {"format": "pigoal-mdp/1", "env": "corridor", "goal_labels": ["right end", "left end"]}
    np.savez(
        path,
        observations=np.arange(length, dtype=np.uint8).reshape(length, 1, 1),
        transitions=np.array([[min(s + 1, length - 1), max(s - 1, 0)] for s in range(length)], dtype=np.uint32),
        goal_inputs=np.array([[1.0], [-1.0]], dtype=np.float32),
        goal_state_offsets=offsets,
        goal_states=np.array([s for g in goal_states for s in g], dtype=np.uint32),
        train_goals=np.array([0, 1], dtype=np.uint32),
        held_out_goals=np.array([], dtype=np.uint32),
        max_steps=np.uint64(max_steps),
        layout_seed=np.uint64(0),
        metadata=np.frombuffer(json.dumps(metadata).encode(), dtype=np.uint8),
    )


class EpisodeSemantics(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.path = os.path.join(self.dir.name, "corridor.npz")
        corridor(self.path)

    def tearDown(self):
        self.dir.cleanup()

    def test_reward_only_when_the_commanded_goal_is_reached_and_no_goal_ids(self):
        env = PigoalEnv(self.path, seed=3)
        for _ in range(20):
            obs, info = env.reset()
            self.assertEqual(info, {})
            goal_state = 5 if obs["goal"][0] > 0 else 0
            self.assertNotEqual(int(obs["observation"][0, 0]), goal_state, "starts are not goal states")
            action = 0 if goal_state == 5 else 1
            while True:
                obs, reward, terminated, truncated, info = env.step(action)
                self.assertEqual(info, {})
                at = int(obs["observation"][0, 0])
                self.assertEqual(reward, 1.0 if at == goal_state else 0.0)
                self.assertEqual(terminated, at == goal_state)
                if terminated or truncated:
                    break
            self.assertTrue(terminated)

    def test_truncation_after_t_steps_is_not_success(self):
        env = PigoalEnv(self.path, seed=1)
        obs, _ = env.reset()
        away = 1 if obs["goal"][0] > 0 else 0
        for step in range(1, 9):
            obs, reward, terminated, truncated, _ = env.step(away)
            self.assertEqual((reward, terminated), (0.0, False))
            self.assertEqual(truncated, step == 8)

    def test_vectorised_environments_reset_and_keep_the_final_observation(self):
        envs = VecEnv(self.path, num_envs=3, seed=11)
        for _ in range(40):
            _, _, rewards, terminated, truncated, info = envs.step([0, 1, 0])
            for i in range(3):
                if terminated[i]:
                    self.assertEqual(rewards[i], 1.0)
                    self.assertIn(int(info["final_observation"][i][0, 0]), (0, 5))
                if not (terminated[i] or truncated[i]):
                    self.assertIsNone(info["final_observation"][i])

    def test_a_foreign_file_is_refused(self):
        bad = os.path.join(self.dir.name, "bad.npz")
        np.savez(bad, metadata=np.frombuffer(b'{"format": "other"}', dtype=np.uint8))
        with self.assertRaisesRegex(ValueError, "is not 'pigoal-mdp/1'"):
            GoalMdp(bad)


if __name__ == "__main__":
    unittest.main()
