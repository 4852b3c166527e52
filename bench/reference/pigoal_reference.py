"""CleanRL-style PyTorch DQN with the goal representations of pigoal's ten methods, on a
`pigoal env export`: a second implementation, written from the paper and the baselines'
papers, for speed comparisons (bench/compare.sh), learning curves (bench/learning-compare.sh)
and the numerics check of every method's losses and gradients (bench/reference/numerics.py).

The agents are pigoal's (crates/agents): the same networks (Nature CNN or a 2-layer MLP per
encoder, Gaussian heads, a 256-unit Q MLP on [z_s, z], bilinear critics that start as the
identity), PyTorch's default initialisation (which burn's equals), and pigoal's default
hyper-parameters and schedule (crates/agents/src/config.rs):

  8 environments in lock step; Adam lr 3e-4, eps 1e-8; each parameter tensor's gradient clipped
  to norm 10 (as burn clips); batch 32; replay 100,000 frames; learning starts at 500 steps;
  one round of updates per 2 environment steps; target copy every 500 steps; ε from 1 to 0.05
  over the first 20% of the steps; γ 0.9; Huber loss (δ = 1); truncation is not terminal.

A round is the method's update steps in order, each its losses at the parameters the step
before left, one backward pass of their sum and one Adam step (an Adam per step, or one for
all with `step_optimizers = "shared"`), as pigoal's crates/agents/src/methods/mod.rs declares
them. The methods and their steps:

  dqn      td: the TD loss, z = μ_φ(g)
  rad      td: the TD loss on an augmented view of g (shift ±4 px for images, ×U(0.6, 1.4) for
           vectors), online and target alike
  ib       td: the TD loss on z ~ φ(g), + β_IB KL(φ(g) ‖ N(0, I)), β_IB = 3e-6
  vae      td: the TD loss on μ_φ(g) held fixed (RIG); elbo: the negative ELBO of g, a
           Gaussian likelihood summed over g's dimensions with the calibrated variance σ² = the
           batch's mean squared error (held fixed), + β_vae KL, β_vae = 1, on φ and the decoder
  curl     td: the TD loss, then the momentum update k ← 0.95 k + 0.05 q of the key encoder;
           contrastive: InfoNCE between φ(aug₁ g) and φ_key(aug₂ g) with a bilinear critic
  pi-goal  eq3: β KL(ψ(s)) + InfoNCE(z_s, z_{s'}) on ψ; eq4: β KL(φ(g)) + InfoNCE(z, ψ(s_g)
           held fixed) on (g, s_g) pairs of reached goals, skipped until there are some; td:
           the TD loss on z ~ φ(g); β = 0.01 (Algorithm 1). Variants: -shared (the policy's
           state encoder is ψ), -mean (TD on μ_φ), -no-infomin (no KL terms), -no-infomax (no
           InfoNCE terms), -joint (one step over the sum of all five losses).

Every InfoNCE masks the candidates whose anchor or positive input equals the anchor's own
(false negatives: copies of the same goal, goal state or frame).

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
import math
import resource
import time
from collections import deque

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from pigoal_env import GoalMdp, PigoalEnv, PigoalVectorEnv  # noqa: E402  (pip install ./python)

HIDDEN = 256
MIN_STD = 1e-4
MASKED_SCORE = -1e9
MIN_VARIANCE = 1e-8
METHODS = ["pi-goal", "dqn", "vae", "rad", "curl", "ib",
           "pi-goal-shared", "pi-goal-mean", "pi-goal-no-infomin", "pi-goal-no-infomax", "pi-goal-joint"]


class Args:
    """pigoal's defaults (crates/agents/src/config.rs)."""
    num_envs = 8
    latent_dim = 50
    learning_rate = 3e-4
    adam_epsilon = 1e-8
    max_grad_norm = 10.0
    gamma = 0.9
    batch_size = 32
    replay_capacity = 100_000
    goal_state_capacity = 10_000
    learning_starts = 500
    train_frequency = 2
    target_update_interval = 500
    exploration_initial, exploration_final, exploration_fraction = 1.0, 0.05, 0.2
    double_dqn = False
    beta = 0.01
    ib_beta = 3e-6
    vae_beta = 1.0
    curl_momentum = 0.05
    augment_shift = 4
    augment_amplitude = (0.6, 1.4)
    step_optimizers = "per-step"



# Where the networks run (`--device`); the environments and the replay stay numpy's.
DEVICE = torch.device("cpu")


def host(tensor):
    """A tensor's values as a numpy array on the host."""
    return tensor.detach().cpu().numpy()

# --- networks ---------------------------------------------------------------------------------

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
        return out[:, : self.latent_dim], F.softplus(out[:, self.latent_dim:]) + MIN_STD


class QNetwork(nn.Module):
    def __init__(self, latent_dim, num_actions):
        super().__init__()
        self.hidden = nn.Linear(2 * latent_dim, HIDDEN)
        self.out = nn.Linear(HIDDEN, num_actions)

    def forward(self, z_s, z):
        return self.out(F.relu(self.hidden(torch.cat([z_s, z], 1))))


class QNets(nn.Module):
    """κ (ψ itself for pi-goal-shared), φ and Q: what every method trains by the TD loss."""

    def __init__(self, obs_shape, goal_shape, num_actions, latent_dim):
        super().__init__()
        self.state_encoder = GaussianEncoder(obs_shape, latent_dim)
        self.goal_encoder_phi = GaussianEncoder(goal_shape, latent_dim)
        self.q_network = QNetwork(latent_dim, num_actions)

    def forward(self, states, goals):
        return self.q_network(self.state_encoder(states)[0], self.goal_encoder_phi(goals)[0])


class Bilinear(nn.Module):
    """The critic f(a, b) = aᵀ W b, W starting as the identity."""

    def __init__(self, latent_dim):
        super().__init__()
        self.weight = nn.Parameter(torch.eye(latent_dim))

    def scores(self, anchors, candidates):
        return anchors @ self.weight @ candidates.T


class Decoder(nn.Module):
    def __init__(self, latent_dim, goal_shape):
        super().__init__()
        self.hidden1 = nn.Linear(latent_dim, HIDDEN)
        self.hidden2 = nn.Linear(HIDDEN, 2 * HIDDEN)
        self.out = nn.Linear(2 * HIDDEN, int(np.prod(goal_shape)))
        self.pixels = len(goal_shape) == 2

    def forward(self, z):
        out = self.out(F.relu(self.hidden2(F.relu(self.hidden1(z)))))
        return torch.sigmoid(out) if self.pixels else out


# --- losses -----------------------------------------------------------------------------------

def kl_to_standard_normal(mean, std):
    return 0.5 * (mean.pow(2) + std.pow(2) - 2.0 * std.log() - 1.0).sum(1).mean()


def row_ids(rows):
    """Equal rows get equal ids."""
    flat = np.ascontiguousarray(rows.reshape(len(rows), -1))
    return np.unique(flat.view(np.dtype((np.void, flat.dtype.itemsize * flat.shape[1]))), return_inverse=True)[1].ravel()


def false_negatives(anchor_rows, positive_rows):
    a, p = row_ids(anchor_rows), row_ids(positive_rows)
    mask = (a[:, None] == a[None, :]) | (p[:, None] == p[None, :])
    np.fill_diagonal(mask, False)
    return torch.from_numpy(mask).to(DEVICE)


def info_nce(critic, anchors, positives, mask):
    scores = critic.scores(anchors, positives).masked_fill(mask, MASKED_SCORE)
    return -F.log_softmax(scores, 1).diagonal().mean()


def sample(gaussian, noise):
    mean, std = gaussian
    return mean + std * noise


def td_loss(args, online, target, batch, goals, sample_goal, draws, fixed_goal=False):
    z_s = online.state_encoder(batch["states"])[0]
    phi = online.goal_encoder_phi(goals)
    z = sample(phi, draws.normal(len(goals))) if sample_goal else phi[0]
    if fixed_goal:
        z = z.detach()
    q_taken = online.q_network(z_s, z).gather(1, batch["actions"][:, None]).squeeze(1)
    with torch.no_grad():
        target_q = target(batch["next_states"], goals)
        if args.double_dqn:
            next_values = target_q.gather(1, online(batch["next_states"], goals).argmax(1, keepdim=True)).squeeze(1)
        else:
            next_values = target_q.max(1).values
        target_values = batch["rewards"] + args.gamma * (1.0 - batch["terminal"]) * next_values
    return {"td": F.smooth_l1_loss(q_taken, target_values)}, q_taken.detach().mean()


# --- methods: each one's networks and round of losses ----------------------------------------

class Dqn(nn.Module):
    steps = ["td"]

    def step_losses(self, step, args, online, target, batch, draws):
        return td_loss(args, online, target, batch, batch["goals"], False, draws)


class Rad(nn.Module):
    steps = ["td"]

    def step_losses(self, step, args, online, target, batch, draws):
        return td_loss(args, online, target, batch, draws.augmented_goals(), False, draws)


class Ib(nn.Module):
    steps = ["td"]

    def step_losses(self, step, args, online, target, batch, draws):
        losses, q_mean = td_loss(args, online, target, batch, batch["goals"], True, draws)
        losses["goal_infomin"] = args.ib_beta * kl_to_standard_normal(*online.goal_encoder_phi(batch["goals"]))
        return losses, q_mean


class Vae(nn.Module):
    """RIG: the TD loss reads φ's mean as a fixed input; the VAE has its own step."""
    steps = ["td", "elbo"]

    def __init__(self, args, online, goal_shape):
        super().__init__()
        self.decoder = Decoder(args.latent_dim, goal_shape)

    def step_losses(self, step, args, online, target, batch, draws):
        goals = batch["goals"]
        if step == "td":
            return td_loss(args, online, target, batch, goals, False, draws, fixed_goal=True)
        posterior = online.goal_encoder_phi(goals)
        reconstructed = self.decoder(sample(posterior, draws.normal(len(goals))))
        squared_error = (reconstructed - goals).pow(2)
        variance = squared_error.mean().detach().clamp_min(MIN_VARIANCE)
        nll = squared_error.sum(1).mean() / (2 * variance) + goals.shape[1] * 0.5 * torch.log(2 * math.pi * variance)
        return {"reconstruction": nll, "vae_kl": args.vae_beta * kl_to_standard_normal(*posterior)}, None


class Curl(nn.Module):
    """CURL's order (curl_sac.py): the critic's step, the key encoder's momentum update, then
    the contrastive step."""
    steps = ["td", "contrastive"]

    def __init__(self, args, online, goal_shape):
        super().__init__()
        self.critic = Bilinear(args.latent_dim)
        self.key_encoder = GaussianEncoder(goal_shape, args.latent_dim).requires_grad_(False)
        self.key_encoder.load_state_dict(online.goal_encoder_phi.state_dict())

    def step_losses(self, step, args, online, target, batch, draws):
        if step == "td":
            return td_loss(args, online, target, batch, batch["goals"], False, draws)
        query_view, key_view = draws.augmented_goals(), draws.augmented_goals()
        queries = online.goal_encoder_phi(query_view)[0]
        with torch.no_grad():
            keys = self.key_encoder(key_view)[0]
        mask = false_negatives(host(batch["goals"]), host(batch["goals"]))
        return {"curl_infonce": info_nce(self.critic, queries, keys, mask)}, None

    @torch.no_grad()
    def after_step(self, step, args, online):
        if step != "td":
            return
        for key, query in zip(self.key_encoder.parameters(), online.goal_encoder_phi.parameters()):
            key.mul_(1.0 - args.curl_momentum).add_(args.curl_momentum * query)


class PiGoal(nn.Module):
    """Algorithm 1: eq3 (line 5), eq4 (line 7, once a commanded goal has been reached), td
    (line 9); the joint variant sums all five losses in one step."""

    def __init__(self, args, online, obs_shape, variant):
        super().__init__()
        self.variant = variant
        if variant != "shared":
            self.state_encoder_psi = GaussianEncoder(obs_shape, args.latent_dim)
        self.state_critic = Bilinear(args.latent_dim)
        self.goal_critic = Bilinear(args.latent_dim)
        self.infomin = variant != "no-infomin"
        self.infomax = variant != "no-infomax"
        self.steps = ["joint"] if variant == "joint" else ["eq3", "eq4", "td"]

    def psi(self, online):
        return online.state_encoder if self.variant == "shared" else self.state_encoder_psi

    def state_bottleneck(self, args, online, states, next_states, draws):
        """Eq. (3): β KL(ψ(s) ‖ N(0, I)) + InfoNCE(z_s, z_{s'})."""
        losses = {}
        current = self.psi(online)(states)
        if self.infomin:
            losses["state_infomin"] = args.beta * kl_to_standard_normal(*current)
        if self.infomax:
            z_s = sample(current, draws.normal(len(states)))
            z_next = sample(self.psi(online)(next_states), draws.normal(len(states)))
            mask = false_negatives(host(states), host(next_states))
            losses["state_infomax"] = info_nce(self.state_critic, z_s, z_next, mask)
        return losses

    def goal_bottleneck(self, args, online, goals, goal_states, weight, draws):
        """Eq. (4): β KL(φ(g) ‖ N(0, I)) + InfoNCE(z, z_{s_g}), ψ held fixed."""
        losses = {}
        goal = online.goal_encoder_phi(goals)
        if self.infomin:
            losses["goal_infomin"] = weight * args.beta * kl_to_standard_normal(*goal)
        if self.infomax:
            z = sample(goal, draws.normal(len(goals)))
            with torch.no_grad():
                z_goal_state = sample(self.psi(online)(goal_states), draws.normal(len(goals)))
            mask = false_negatives(host(goals), host(goal_states))
            losses["goal_infomax"] = weight * info_nce(self.goal_critic, z, z_goal_state, mask)
        return losses

    def joint_losses(self, args, online, target, batch, draws):
        losses = self.state_bottleneck(args, online, batch["states"], batch["next_states"], draws)
        pairs = draws.goal_state_pairs()
        # Until two commanded goals are reached, stand-in pairs (the minibatch's goals and next
        # states) weighted 0, as the first edition's joint update did.
        weight = 1.0 if pairs is not None else 0.0
        goals, goal_states = pairs if pairs is not None else (batch["goals"], batch["next_states"])
        losses.update(self.goal_bottleneck(args, online, goals, goal_states, weight, draws))
        td, q_mean = td_loss(args, online, target, batch, batch["goals"], True, draws)
        return {**td, **losses}, q_mean

    def step_losses(self, step, args, online, target, batch, draws):
        if step == "joint":
            return self.joint_losses(args, online, target, batch, draws)
        if step == "eq3":
            return self.state_bottleneck(args, online, batch["states"], batch["next_states"], draws), None
        if step == "eq4":
            pairs = draws.goal_state_pairs()
            if pairs is None:
                return None
            return self.goal_bottleneck(args, online, *pairs, 1.0, draws), None
        return td_loss(args, online, target, batch, batch["goals"], self.variant != "mean", draws)


def build_method(name, args, online, obs_shape, goal_shape):
    if name.startswith("pi-goal"):
        return PiGoal(args, online, obs_shape, name[len("pi-goal-"):] or "full")
    return {"dqn": lambda: Dqn(), "rad": lambda: Rad(), "ib": lambda: Ib(),
            "vae": lambda: Vae(args, online, goal_shape), "curl": lambda: Curl(args, online, goal_shape)}[name]()


def trained_parameters(online, method):
    return [p for p in [*online.parameters(), *method.parameters()] if p.requires_grad]


def make_optimizers(args, parameters, method):
    """An Adam per update step, or one for all (`step_optimizers`), each over every trained
    parameter: a step steps only the parameters its losses reach (their gradients are None
    otherwise, which torch's Adam skips)."""
    count = len(method.steps) if args.step_optimizers == "per-step" else 1
    return [torch.optim.Adam(parameters, lr=args.learning_rate, eps=args.adam_epsilon) for _ in range(count)]


# --- training ---------------------------------------------------------------------------------

def augment(goals, pixels, shape, args, rng):
    """RAD's augmentations: shift ±`augment_shift` px with edges replicated, or ×U(lo, hi)."""
    if not pixels:
        return goals * rng.uniform(*args.augment_amplitude, size=(len(goals), 1)).astype(np.float32)
    height, width = shape
    out = np.empty_like(goals)
    for i, image in enumerate(goals.reshape(-1, height, width)):
        dx, dy = rng.integers(-args.augment_shift, args.augment_shift + 1, 2)
        ys = np.clip(np.arange(height) + dy, 0, height - 1)
        xs = np.clip(np.arange(width) + dx, 0, width - 1)
        out[i] = image[ys][:, xs].reshape(-1)
    return out


class TrainingDraws:
    """A round's random inputs: torch's generator for noise, numpy's for augmentation and
    the goal-state buffer."""

    def __init__(self, args, rng, goals, pixels, goal_shape, goal_states):
        self.args, self.rng, self.goals, self.pixels = args, rng, goals, pixels
        self.goal_shape, self.goal_states = goal_shape, goal_states

    def normal(self, rows):
        return torch.randn(rows, self.args.latent_dim)

    def augmented_goals(self):
        return torch.from_numpy(augment(host(self.goals), self.pixels, self.goal_shape, self.args, self.rng)).to(DEVICE)

    def goal_state_pairs(self):
        if self.goal_states is None or self.goal_states.size < 2:
            return None
        goals, states = self.goal_states.sample(self.rng, self.args.batch_size)
        return as_input(goals, self.pixels), as_input(states, True)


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
        """`batch` pairs: distinct once the buffer holds that many; before, every pair once and
        the rest drawn again (pigoal's rule: its seeds' minibatches have equal rows)."""
        if self.size >= batch:
            index = rng.choice(self.size, batch, replace=False)
        else:
            index = np.concatenate([np.arange(self.size), rng.integers(0, self.size, batch - self.size)])
        return self.goals[index], self.states[index]


def as_input(array, pixels):
    tensor = torch.from_numpy(np.ascontiguousarray(array)).to(DEVICE)
    return tensor.float().div_(255.0).flatten(1) if pixels else tensor.float()


def evaluate(online, mdp, episodes, num_envs, seed=0x00E7A15E):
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
        env = PigoalEnv(mdp, "train", stream=i, goals_in_turn=schedule)
        for episode in range(len(schedule)):
            obs, _ = env.reset(seed=seed if episode == 0 else None)
            while True:
                # The environment's arrays are batches of one already: (1, H, W) images.
                goal = obs["goal"] if goal_pixels else obs["goal"][None]
                with torch.no_grad():
                    q = online(as_input(obs["observation"], True), as_input(goal, goal_pixels))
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


def clip_and_step(args, optimizer, parameters):
    """Each tensor's gradient clipped to its own norm, as burn clips, then one Adam step."""
    for p in parameters:
        if p.grad is not None:
            torch.nn.utils.clip_grad_norm_([p], args.max_grad_norm)
    optimizer.step()


def update(args, optimizers, parameters, method, online, target, batch, draws, on_gradients=None):
    """One round: the method's steps in order, each its losses at the parameters the step
    before left, one backward pass of their sum, one clipped Adam step (its own, or the shared
    one), then the method's after-step (CURL's momentum update after its TD step). Returns the
    round's losses; `on_gradients(step, losses)` sees each step's gradients before its Adam
    step."""
    round_losses = {}
    for index, step in enumerate(method.steps):
        out = method.step_losses(step, args, online, target, batch, draws)
        if out is None:
            continue
        losses, _ = out
        for p in parameters:
            p.grad = None
        sum(losses.values()).backward()
        if on_gradients is not None:
            on_gradients(step, losses)
        clip_and_step(args, optimizers[index if args.step_optimizers == "per-step" else 0], parameters)
        if hasattr(method, "after_step"):
            method.after_step(step, args, online)
        round_losses.update(losses)
    return round_losses


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--export", required=True)
    parser.add_argument("--method", choices=METHODS, default="dqn")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-interval", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--no-eval", action="store_true", help="skip the evaluations (timing runs)")
    parser.add_argument("--device", default="cpu", help="torch's device: cpu (default) or cuda")
    cli = parser.parse_args()
    global DEVICE
    DEVICE = torch.device(cli.device)
    # Modules, parameters and the noise draws are made on the device; numpy's arrays are moved.
    torch.set_default_device(DEVICE)
    args = Args()

    torch.manual_seed(cli.seed)
    rng = np.random.default_rng(cli.seed)
    mdp = GoalMdp(cli.export)
    envs = PigoalVectorEnv(mdp, args.num_envs)
    obs_shape, goal_shape = mdp.observations.shape[1:], mdp.goal_inputs.shape[1:]
    goal_pixels = mdp.goal_inputs.dtype == np.uint8
    online = QNets(obs_shape, goal_shape, mdp.num_actions, args.latent_dim)
    target = QNets(obs_shape, goal_shape, mdp.num_actions, args.latent_dim)
    target.load_state_dict(online.state_dict())
    method = build_method(cli.method, args, online, obs_shape, goal_shape)
    parameters = trained_parameters(online, method)
    optimizers = make_optimizers(args, parameters, method)
    goal_states = GoalStateBuffer(args.goal_state_capacity, obs_shape, goal_shape, mdp.goal_inputs.dtype) \
        if cli.method.startswith("pi-goal") else None
    replay = Replay(args.replay_capacity, obs_shape, goal_shape, mdp.goal_inputs.dtype)

    def unbatched_channels(obs):
        """(N, H, W) frames and the goals as the replay stores them, from the env's (N, 1, H, W)."""
        return obs["observation"][:, 0], obs["goal"][:, 0] if goal_pixels else obs["goal"]

    observations, goals = unbatched_channels(envs.reset(seed=cli.seed)[0])
    recent, episodes, updates, env_steps = deque(maxlen=100), 0, 0, 0
    act_seconds, started, interval_start, interval_steps = 0.0, time.perf_counter(), time.perf_counter(), 0
    while env_steps < cli.steps:
        progress = min(env_steps / max(args.exploration_fraction * cli.steps, 1.0), 1.0)
        epsilon = args.exploration_initial + progress * (args.exploration_final - args.exploration_initial)
        tic = time.perf_counter()
        with torch.no_grad():
            greedy = online(as_input(observations, True), as_input(goals, goal_pixels)).argmax(1).cpu().numpy()
        act_seconds += time.perf_counter() - tic
        explore = rng.random(args.num_envs) < epsilon
        actions = np.where(explore, rng.integers(0, mdp.num_actions, args.num_envs), greedy)
        next_obs, rewards, terminated, truncated, info = envs.step(actions)
        next_observations, next_goals = unbatched_channels(next_obs)
        for i in range(args.num_envs):
            final = info["final_obs"][i]["observation"][0] if info.get("_final_obs", [False] * args.num_envs)[i] else None
            replay.add(observations[i], final if final is not None else next_observations[i], goals[i], actions[i], rewards[i])
            if goal_states is not None and terminated[i]:
                goal_states.add(goals[i], final)
            if terminated[i] or truncated[i]:
                episodes += 1
                recent.append(bool(terminated[i]))
        observations, goals = next_observations, next_goals
        before, env_steps = env_steps, env_steps + args.num_envs
        interval_steps += args.num_envs
        while updates < max(env_steps - args.learning_starts, 0) // args.train_frequency:
            s, s2, g, a, r = replay.sample(rng, args.batch_size)
            reward = torch.from_numpy(r).to(DEVICE)
            # Rewards are 1 exactly where the step reached the goal, which is terminal.
            batch = {"states": as_input(s, True), "next_states": as_input(s2, True), "goals": as_input(g, goal_pixels),
                     "actions": torch.from_numpy(a).to(DEVICE), "rewards": reward, "terminal": reward}
            draws = TrainingDraws(args, rng, batch["goals"], goal_pixels, goal_shape, goal_states)
            update(args, optimizers, parameters, method, online, target, batch, draws)
            updates += 1
        if env_steps // args.target_update_interval > before // args.target_update_interval:
            target.load_state_dict(online.state_dict())
        if env_steps // cli.log_interval > before // cli.log_interval or env_steps >= cli.steps:
            now = time.perf_counter()
            evaluation = "" if cli.no_eval else f" eval {evaluate(online, mdp, cli.eval_episodes, args.num_envs):.3f}"
            print(f"steps {env_steps:>8} episodes {episodes:>6} train {sum(recent) / max(len(recent), 1):.3f}{evaluation} "
                  f"ε {epsilon:.3f} sps {interval_steps / (now - interval_start):.0f}", flush=True)
            interval_start, interval_steps = time.perf_counter(), 0
    elapsed = time.perf_counter() - started
    summary = {
        "method": cli.method,
        "sps": env_steps / elapsed,
        "updates_per_second": updates / elapsed,
        "action_latency_ms": 1000 * act_seconds / (env_steps / args.num_envs),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "torch_threads": torch.get_num_threads(),
    }
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
