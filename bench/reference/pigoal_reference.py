"""CleanRL-style PyTorch DQN and PI-Goal, the same agents as pigoal's `dqn` and `pi-goal`
methods, on a `pigoal env export`.

A speed peer and a second implementation: the same networks (Nature CNN or a 2-layer MLP per
encoder, Gaussian heads with d_z = 50, a 256-unit Q MLP on [z_s, z], bilinear critics that
start as the identity), PyTorch's default initialisation (which burn's equals), and pigoal's
default hyper-parameters and update schedule (crates/agents/src/config.rs):

  8 environments in lock step; Adam lr 3e-4, eps 1e-8; each parameter tensor's gradient clipped
  to norm 10 (as burn clips); batch 32; replay 100,000 frames; learning starts at 500 steps;
  one update per 2 environment steps; target copy every 500 steps; ε from 1 to 0.05 over the
  first 20% of the steps; γ 0.9; Huber loss (δ = 1); truncation is not terminal.

PI-Goal (crates/agents/src/methods/pi_goal.rs) adds, on the same minibatch and before the TD
update, each with its own Adam as pigoal's update round has:

  Eq. (3)  β KL(ψ(s) ‖ N(0, I)) + InfoNCE(z_s, z_{s'}),  z_s ~ ψ(s), z_{s'} ~ ψ(s')  (ψ, critic)
  Eq. (4)  β KL(φ(g) ‖ N(0, I)) + InfoNCE(z, z_{s_g}),   z ~ φ(g), z_{s_g} ~ ψ(s_g) held fixed
           on up to 32 distinct (g, s_g) pairs of a 10,000-pair buffer of the goal inputs and
           final observations of episodes that reached their goal  (φ, critic)

with β = 0.01; the TD loss then samples z ~ φ(g) (the policy acts on φ's and κ's means, as the
target network does).

It differs from pigoal in what cannot matter for speed or for the learning curve in
distribution: its own generators (numpy, torch), and a replay memory of plain transition
arrays rather than pigoal's linked trajectories.

    python bench/reference/pigoal_reference.py --export om-tiny.npz --method pi-goal --steps 5000

It prints one line per logging interval (steps, training success over the last 100 episodes,
greedy success on 200 episodes every goal commanded equally, SPS) and, at the end, a JSON line
with the timings (`"summary"`): SPS end to end, updates per second, action-selection latency
and peak resident memory.
"""

import argparse
import json
import os
import resource
import sys
import time
from collections import deque

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "python"))
from pigoal_env import GoalMdp, PigoalEnv, VecEnv  # noqa: E402

HIDDEN = 256
MIN_STD = 1e-4


class ConvTorso(nn.Module):
    """The DQN ("Nature") torso: 32 8×8/4, 64 4×4/2, 64 3×3/1, then a linear layer."""

    def __init__(self, height, width):
        super().__init__()
        out = lambda side: ((side - 8) // 4 + 1 - 4) // 2 + 1 - 2  # noqa: E731
        self.shape = (height, width)
        self.conv1 = nn.Conv2d(1, 32, 8, stride=4)
        self.conv2 = nn.Conv2d(32, 64, 4, stride=2)
        self.conv3 = nn.Conv2d(64, 64, 3)
        self.linear = nn.Linear(64 * out(height) * out(width), HIDDEN)

    def forward(self, pixels):
        x = pixels.view(-1, 1, *self.shape)
        x = F.relu(self.conv3(F.relu(self.conv2(F.relu(self.conv1(x))))))
        return F.relu(self.linear(x.flatten(1)))


class MlpTorso(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.layer1 = nn.Linear(dim, HIDDEN)
        self.layer2 = nn.Linear(HIDDEN, HIDDEN)

    def forward(self, x):
        return F.relu(self.layer2(F.relu(self.layer1(x))))


class GaussianEncoder(nn.Module):
    """input → (μ, σ), σ = softplus(·) + 1e-4."""

    def __init__(self, shape, latent_dim):
        super().__init__()
        self.torso = ConvTorso(*shape) if len(shape) == 2 else MlpTorso(shape[0])
        self.head = nn.Linear(HIDDEN, 2 * latent_dim)
        self.latent_dim = latent_dim

    def forward(self, x):
        out = self.head(self.torso(x))
        return out[:, : self.latent_dim], F.softplus(out[:, self.latent_dim :]) + MIN_STD


class Bilinear(nn.Module):
    """The critic f(a, b) = aᵀ W b, W starting as the identity."""

    def __init__(self, latent_dim):
        super().__init__()
        self.weight = nn.Parameter(torch.eye(latent_dim))

    def scores(self, anchors, candidates):
        return anchors @ self.weight @ candidates.T


class Agent(nn.Module):
    """κ (state encoder), φ (goal encoder) and Q, and for PI-Goal ψ with the two critics."""

    def __init__(self, observation_shape, goal_shape, num_actions, latent_dim, pi_goal):
        super().__init__()
        self.kappa = GaussianEncoder(observation_shape, latent_dim)
        self.phi = GaussianEncoder(goal_shape, latent_dim)
        self.q_hidden = nn.Linear(2 * latent_dim, HIDDEN)
        self.q_out = nn.Linear(HIDDEN, num_actions)
        if pi_goal:
            self.psi = GaussianEncoder(observation_shape, latent_dim)
            self.state_critic = Bilinear(latent_dim)
            self.goal_critic = Bilinear(latent_dim)

    def q(self, z_s, z):
        return self.q_out(F.relu(self.q_hidden(torch.cat([z_s, z], 1))))

    def forward(self, states, goals):
        return self.q(self.kappa(states)[0], self.phi(goals)[0])

    def rl_parameters(self):
        return [p for m in (self.kappa, self.phi, self.q_hidden, self.q_out) for p in m.parameters()]


def kl_to_standard_normal(mean, std):
    return 0.5 * (mean.pow(2) + std.pow(2) - 2.0 * std.log() - 1.0).sum(1).mean()


def info_nce(critic, anchors, positives):
    return -F.log_softmax(critic.scores(anchors, positives), 1).diagonal().mean()


def sample(gaussian):
    mean, std = gaussian
    return mean + std * torch.randn_like(mean)


class GoalStateBuffer:
    """(g, s_g) pairs of episodes that reached their commanded goal, in a ring."""

    def __init__(self, capacity, obs_shape, goal_shape, goal_dtype):
        self.goals = np.zeros((capacity, *goal_shape), goal_dtype)
        self.states = np.zeros((capacity, *obs_shape), np.uint8)
        self.capacity, self.size, self.position = capacity, 0, 0

    def add(self, goal, goal_state):
        self.goals[self.position], self.states[self.position] = goal, goal_state
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng, batch):
        index = rng.choice(self.size, min(batch, self.size), replace=False)
        return self.goals[index], self.states[index]


def as_input(array, pixels):
    tensor = torch.from_numpy(np.ascontiguousarray(array))
    return tensor.float().div_(255.0).flatten(1) if pixels else tensor.float()


def evaluate(agent, mdp, episodes, num_envs, seed=0x00E7A15E):
    """Greedy success on pigoal's evaluation episodes: `episodes` rounded up to cover every
    goal equally, episode k commanding goal k mod G, environment i running episodes i, i + N, …
    with starts from stream i of pigoal's evaluation seed."""
    goals = mdp.train_goals
    episodes = -(-episodes // len(goals)) * len(goals)
    num_envs = min(num_envs, episodes)
    goal_pixels = mdp.goal_inputs.dtype == np.uint8
    successes = 0
    for i in range(num_envs):
        schedule = [int(goals[k % len(goals)]) for k in range(i, episodes, num_envs)]
        env = PigoalEnv(mdp, "train", seed, i, goals_in_turn=schedule)
        for _ in schedule:
            obs, _ = env.reset()
            while True:
                with torch.no_grad():
                    q = agent(as_input(obs["observation"][None], True), as_input(obs["goal"][None], goal_pixels))
                obs, _, terminated, truncated, _ = env.step(int(q.argmax(1)))
                if terminated or truncated:
                    successes += int(terminated)
                    break
    return successes / episodes


class Replay:
    """Transitions in preallocated arrays, sampled uniformly."""

    def __init__(self, capacity, obs_shape, goal_shape, goal_dtype):
        self.obs = np.zeros((capacity, *obs_shape), np.uint8)
        self.next_obs = np.zeros((capacity, *obs_shape), np.uint8)
        self.goals = np.zeros((capacity, *goal_shape), goal_dtype)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.capacity, self.size, self.position = capacity, 0, 0

    def add(self, obs, next_obs, goal, action, reward):
        i = self.position
        self.obs[i], self.next_obs[i], self.goals[i] = obs, next_obs, goal
        self.actions[i], self.rewards[i] = action, reward
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng, batch):
        index = rng.integers(0, self.size, batch)
        return self.obs[index], self.next_obs[index], self.goals[index], self.actions[index], self.rewards[index]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--export", required=True)
    parser.add_argument("--method", choices=["dqn", "pi-goal"], default="dqn")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-interval", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--no-eval", action="store_true", help="skip the evaluations (timing runs)")
    args = parser.parse_args()

    num_envs, latent_dim, lr, batch, capacity = 8, 50, 3e-4, 32, 100_000
    learning_starts, train_frequency, target_interval, gamma = 500, 2, 500, 0.9
    eps_start, eps_end, eps_fraction, max_grad_norm = 1.0, 0.05, 0.2, 10.0
    beta, goal_state_capacity = 0.01, 10_000
    pi_goal = args.method == "pi-goal"

    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    mdp = GoalMdp(args.export)
    envs = VecEnv(mdp, num_envs, args.seed)
    obs_shape, goal_shape = mdp.observations.shape[1:], mdp.goal_inputs.shape[1:]
    goal_pixels = mdp.goal_inputs.dtype == np.uint8
    agent = Agent(obs_shape, goal_shape, mdp.num_actions, latent_dim, pi_goal)
    target = Agent(obs_shape, goal_shape, mdp.num_actions, latent_dim, pi_goal)
    target.load_state_dict(agent.state_dict())
    adam = lambda params: torch.optim.Adam(params, lr=lr, eps=1e-8)  # noqa: E731
    optimizer = adam(agent.rl_parameters())
    if pi_goal:
        state_optimizer = adam([*agent.psi.parameters(), *agent.state_critic.parameters()])
        goal_optimizer = adam([*agent.phi.parameters(), *agent.goal_critic.parameters()])
        goal_states = GoalStateBuffer(goal_state_capacity, obs_shape, goal_shape, mdp.goal_inputs.dtype)
    replay = Replay(capacity, obs_shape, goal_shape, mdp.goal_inputs.dtype)

    def step(opt, loss):
        """One update: its own backward pass, each tensor's gradient clipped, its own Adam."""
        agent.zero_grad(set_to_none=True)
        loss.backward()
        for p in agent.parameters():
            if p.grad is not None:
                torch.nn.utils.clip_grad_norm_([p], max_grad_norm)
        opt.step()

    observations, goals = envs.observations()
    recent, episodes, updates, env_steps = deque(maxlen=100), 0, 0, 0
    act_seconds, started, interval_start, interval_steps = 0.0, time.perf_counter(), time.perf_counter(), 0
    while env_steps < args.steps:
        epsilon = eps_start + min(env_steps / max(eps_fraction * args.steps, 1.0), 1.0) * (eps_end - eps_start)
        tic = time.perf_counter()
        with torch.no_grad():
            greedy = agent(as_input(observations, True), as_input(goals, goal_pixels)).argmax(1).numpy()
        act_seconds += time.perf_counter() - tic
        explore = rng.random(num_envs) < epsilon
        actions = np.where(explore, rng.integers(0, mdp.num_actions, num_envs), greedy)
        next_observations, next_goals, rewards, terminated, truncated, info = envs.step(actions)
        for i in range(num_envs):
            final = info["final_observation"][i]
            replay.add(observations[i], final if final is not None else next_observations[i], goals[i], actions[i], rewards[i])
            if pi_goal and terminated[i]:
                goal_states.add(goals[i], final)
            if terminated[i] or truncated[i]:
                episodes += 1
                recent.append(bool(terminated[i]))
        observations, goals = next_observations, next_goals
        before, env_steps = env_steps, env_steps + num_envs
        interval_steps += num_envs
        while updates < max(env_steps - learning_starts, 0) // train_frequency:
            s, s2, g, a, r = replay.sample(rng, batch)
            s, s2, g = as_input(s, True), as_input(s2, True), as_input(g, goal_pixels)
            if pi_goal:
                # Eq. (3): ψ on adjacent frames.
                now, after = agent.psi(s), agent.psi(s2)
                loss = beta * kl_to_standard_normal(*now) + info_nce(agent.state_critic, sample(now), sample(after))
                step(state_optimizer, loss)
                # Eq. (4): φ on reached goals' final frames, ψ held fixed.
                if goal_states.size >= 2:
                    gg, sg = goal_states.sample(rng, batch)
                    goal = agent.phi(as_input(gg, goal_pixels))
                    with torch.no_grad():
                        z_goal_state = sample(agent.psi(as_input(sg, True)))
                    loss = beta * kl_to_standard_normal(*goal) + info_nce(agent.goal_critic, sample(goal), z_goal_state)
                    step(goal_optimizer, loss)
            with torch.no_grad():
                # Rewards are 1 exactly where the step reached the goal, which is terminal.
                target_values = torch.from_numpy(r) + gamma * (1.0 - torch.from_numpy(r)) * target(s2, g).max(1).values
            z = sample(agent.phi(g)) if pi_goal else agent.phi(g)[0]
            q_taken = agent.q(agent.kappa(s)[0], z).gather(1, torch.from_numpy(a)[:, None]).squeeze(1)
            step(optimizer, F.smooth_l1_loss(q_taken, target_values))
            updates += 1
        if env_steps // target_interval > before // target_interval:
            target.load_state_dict(agent.state_dict())
        if env_steps // args.log_interval > before // args.log_interval or env_steps >= args.steps:
            now = time.perf_counter()
            evaluation = "" if args.no_eval else f" eval {evaluate(agent, mdp, args.eval_episodes, num_envs):.3f}"
            print(f"steps {env_steps:>8} episodes {episodes:>6} train {sum(recent) / max(len(recent), 1):.3f}{evaluation} "
                  f"ε {epsilon:.3f} sps {interval_steps / (now - interval_start):.0f}", flush=True)
            interval_start, interval_steps = time.perf_counter(), 0
    elapsed = time.perf_counter() - started
    summary = {
        "method": args.method,
        "sps": env_steps / elapsed,
        "updates_per_second": updates / elapsed,
        "action_latency_ms": 1000 * act_seconds / (env_steps / num_envs),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "torch_threads": torch.get_num_threads(),
    }
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
