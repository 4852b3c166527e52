"""Stable-Baselines3's DQN on one of pigoal's worlds, through its Gymnasium id.

    pigoal env export --env object-search --preset small --out os-small.npz
    python3 -m pip install ./python stable-baselines3
    python3 python/examples/sb3_dqn.py os-small.npz pigoal/ObjectSearch-small-v0 --steps 40000

SB3's MultiInputPolicy reads the observation dict as pigoal presents it: the (1, H, W) uint8
frame (and an image goal) through its NatureCNN, a text goal's embedding through an MLP. The
hyper-parameters follow pigoal's defaults where SB3 has them (γ 0.9, learning rate 3e-4, batch
32, an update every 2 steps from step 500, target copy every 500 steps, ε from 1 to 0.05 over
the first 20%); the networks are SB3's, not pigoal's, so this is a Gymnasium user's baseline,
not the paper's DQN. The success rate printed is the greedy policy's on the training goals.
"""

import argparse

import gymnasium
import numpy as np
import pigoal_env  # noqa: F401  (registers the pigoal/... ids)
from stable_baselines3 import DQN


def success_rate(model, env, episodes, seed):
    successes = 0
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(int(action))
            if terminated or truncated:
                successes += int(terminated)
                obs, _ = env.reset()
                break
    return successes / episodes


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("export", help="the file of `pigoal env export`")
    parser.add_argument("env_id", help="its id, e.g. pigoal/ObjectSearch-small-v0")
    parser.add_argument("--steps", type=int, default=40_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=200)
    args = parser.parse_args()

    env = gymnasium.make(args.env_id, path=args.export)
    model = DQN(
        "MultiInputPolicy",
        env,
        gamma=0.9,
        learning_rate=3e-4,
        batch_size=32,
        buffer_size=100_000,
        learning_starts=500,
        train_freq=2,
        target_update_interval=500,
        exploration_fraction=0.2,
        exploration_final_eps=0.05,
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.steps)
    evaluation = gymnasium.make(args.env_id, path=args.export)
    rate = success_rate(model, evaluation, args.eval_episodes, seed=np.uint32(0x00E7A15E).item())
    print(f"{args.env_id}: greedy success {rate:.3f} over {args.eval_episodes} episodes after {args.steps} steps")


if __name__ == "__main__":
    main()
