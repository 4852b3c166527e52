"""The numerics check's expected values, computed by the PyTorch reference
(pigoal_reference.py) from pigoal's own initial weights, minibatch and random draws: each
update step of each method's first round, its losses and the gradient of their sum (taken
after the Adam steps of the steps before it), and the losses of a few rounds with their Adam
steps and every trained parameter's change over them.

    cargo run --release -p pigoal-numerics --example numerics_cases -- /tmp/cases
    python bench/reference/numerics.py /tmp/cases bench/reference/fixtures/numerics.json

The cases (crates/numerics/src/lib.rs) hold, per method and goal form, the weights of a
freshly seeded agent (`nets.*`, `method.*`, burn's layout: a Linear weight is [in, out]), the
minibatch (`batch.*`), Eq. (4)'s goal-state pairs (`pairs.*`), and every draw of the round in
order (`draw.N.normal`, `draw.N.augmented_goals`; the first round's come first). The fixture
records, per case and per step of the first round, the step's losses and, per parameter, the
gradient's norm, sum and values (all of them for tensors of up to 256 elements, else the 64 at indices k·n/64), in
burn's layout; and under `rounds`, every round's losses and each trained parameter's change,
summarised the same way. crates/numerics/tests/numerics.rs
compares pigoal against it, so CI needs no torch.
"""

import json
import os
import struct
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(__file__))
import pigoal_reference as ref  # noqa: E402

FULL = 256
SAMPLES = 64


def read_safetensors(path):
    with open(path, "rb") as f:
        (length,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(length))
        data = f.read()
    arrays = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        start, end = info["data_offsets"]
        arrays[name] = np.frombuffer(data[start:end], dtype="<f4").reshape(info["shape"]).copy()
    return arrays


def torch_path(name):
    """pigoal's parameter path as the reference's module path: without the prefix and without
    burn's enum variant ("torso.Conv.conv1" → "torso.conv1")."""
    parts = name.split(".")[1:]
    return ".".join(p for p in parts if p not in ("Conv", "Mlp"))


def parameter(module, path):
    for part in path.split("."):
        module = getattr(module, part)
    return module


def is_linear_weight(module, path):
    owner = parameter(module, path.rsplit(".", 1)[0])
    return isinstance(owner, torch.nn.Linear) and path.endswith(".weight")


class ReplayedDraws:
    """The case's draws, handed out in the order pigoal made them."""

    def __init__(self, arrays, pairs):
        self.draws = sorted(((int(k.split(".")[1]), k.split(".")[2], v) for k, v in arrays.items() if k.startswith("draw.")))
        self.pairs = pairs

    def take(self, kind):
        index, found, values = self.draws.pop(0)
        assert found == kind, f"draw {index} is {found}, the reference asked for {kind}"
        return torch.from_numpy(values)

    def normal(self, rows):
        noise = self.take("normal")
        assert noise.shape[0] == rows, (noise.shape, rows)
        return noise

    def augmented_goals(self):
        return self.take("augmented_goals")

    def goal_state_pairs(self):
        return self.pairs


def load_case(directory, case):
    """The case's description, arrays and hyper-parameters, its minibatch, and the reference's
    networks holding pigoal's initial weights: (description, arrays, args, batch, online,
    target, method, owners)."""
    with open(os.path.join(directory, f"{case}.json")) as f:
        description = json.load(f)
    arrays = read_safetensors(os.path.join(directory, f"{case}.safetensors"))
    args = ref.Args()
    for key, value in description["config"].items():
        setattr(args, key, tuple(value) if isinstance(value, list) else value)
    batch = {k.split(".", 1)[1]: torch.from_numpy(v) for k, v in arrays.items() if k.startswith("batch.")}
    batch["actions"] = batch["actions"].long()
    side = int(round(np.sqrt(batch["states"].shape[1])))
    obs_shape = (side, side)
    goal_shape = obs_shape if description["goal"] == "image" else (batch["goals"].shape[1],)
    num_actions = arrays["nets.q_network.out.bias"].shape[0]

    torch.manual_seed(0)
    online = ref.QNets(obs_shape, goal_shape, num_actions, args.latent_dim)
    method = ref.build_method(description["method"], args, online, obs_shape, goal_shape)
    owners = {"nets": online, "method": method}
    with torch.no_grad():
        for name, values in trained_names(arrays, owners, all_parameters=True):
            path = torch_path(name)
            tensor = torch.from_numpy(values.T.copy() if is_linear_weight(owners[name.split(".")[0]], path) else values)
            parameter(owners[name.split(".")[0]], path).copy_(tensor)
    target = ref.QNets(obs_shape, goal_shape, num_actions, args.latent_dim)
    target.load_state_dict(online.state_dict())
    return description, arrays, args, batch, online, target, method, owners


def trained_names(arrays, owners, all_parameters=False):
    """(name, initial values) of the case's parameters: every one, or only those Adam steps
    (not CURL's key encoder)."""
    for name, values in arrays.items():
        prefix = name.split(".")[0]
        if prefix not in owners:
            continue
        if all_parameters or parameter(owners[prefix], torch_path(name)).requires_grad:
            yield name, values


def in_burn_layout(owners, name, tensor):
    """A parameter-shaped tensor as float64, transposed to burn's layout for a Linear weight."""
    values = tensor.detach().numpy().astype(np.float64)
    return values.T if is_linear_weight(owners[name.split(".")[0]], torch_path(name)) else values


def summary(values):
    """The norm, the sum and the sampled values (all of them up to 256, else 64 at k·n/64)."""
    flat = values.ravel()
    indices = np.arange(flat.size) if flat.size <= FULL else (np.arange(SAMPLES) * flat.size) // SAMPLES
    return {
        "shape": list(values.shape),
        "norm": float(np.linalg.norm(flat)),
        "sum": float(flat.sum()),
        "values": [float(np.float32(v)) for v in flat[indices]],
    }


def replayed_draws(arrays):
    return ReplayedDraws(arrays, (torch.from_numpy(arrays["pairs.goals"]), torch.from_numpy(arrays["pairs.goal_states"])))


def first_round(directory, case):
    """Each step of the first round: its losses and the gradient of their sum for every trained
    parameter (zeros where the step does not reach it), each step's taken at the parameters
    the Adam steps of the steps before it left."""
    description, arrays, args, batch, online, target, method, owners = load_case(directory, case)
    parameters = ref.trained_parameters(online, method)
    optimizers = ref.make_optimizers(args, parameters, method)
    steps = []

    def record(step, losses):
        gradients = {}
        for name, _ in trained_names(arrays, owners):
            param = parameter(owners[name.split(".")[0]], torch_path(name))
            grad = param.grad if param.grad is not None else torch.zeros_like(param)
            gradients[name] = summary(in_burn_layout(owners, name, grad))
        steps.append({"step": step, "losses": {k: float(v.detach()) for k, v in losses.items()}, "gradients": gradients})

    ref.update(args, optimizers, parameters, method, online, target, batch, replayed_draws(arrays), record)
    return steps


def rounds(directory, case):
    """The case's rounds through the reference's training step (`update`: the method's steps,
    each with its Adam step, each tensor's gradient clipped, and the after-steps), the target
    networks held at the initial weights: each round's losses, and every trained parameter's
    change over all rounds (its value after the last minus its initial value)."""
    description, arrays, args, batch, online, target, method, owners = load_case(directory, case)
    parameters = ref.trained_parameters(online, method)
    optimizers = ref.make_optimizers(args, parameters, method)
    draws = replayed_draws(arrays)
    losses_per_round = []
    for _ in range(description["rounds"]):
        losses = ref.update(args, optimizers, parameters, method, online, target, batch, draws)
        losses_per_round.append({k: float(v.detach()) for k, v in losses.items()})
    assert not draws.draws, f"{case}: the reference left {len(draws.draws)} of pigoal's draws unused"
    changes = {}
    for name, initial in trained_names(arrays, owners):
        final = in_burn_layout(owners, name, parameter(owners[name.split(".")[0]], torch_path(name)))
        changes[name] = summary(final - initial.astype(np.float64))
    return {"count": description["rounds"], "losses": losses_per_round, "changes": changes}


def run_case(directory, case):
    return {"steps": first_round(directory, case), "rounds": rounds(directory, case)}


def main():
    directory, out = sys.argv[1], sys.argv[2]
    cases = sorted(name[:-5] for name in os.listdir(directory) if name.endswith(".json"))
    fixture = {
        "generated_by": "bench/reference/numerics.py",
        "torch": torch.__version__,
        "cases": {case: run_case(directory, case) for case in cases},
    }
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    with open(out, "w") as f:
        json.dump(fixture, f, sort_keys=True)
        f.write("\n")
    print(f"{len(cases)} cases → {out}")


if __name__ == "__main__":
    main()
