"""A finite goal-conditioned world in pigoal's ``pigoal-mdp/1`` format: ``GoalMdp`` reads one
(``pigoal env export`` writes the built-in benchmarks so), ``write_mdp`` writes a user's own.

The format is a NumPy ``.npz`` of plain arrays (``crates/envs/src/world_file/mod.rs`` documents
each): every state's grey image, the next state of every state and action, every goal's
input (an image or a vector), each goal's goal states, the two goal pools, T, the layout seed,
and UTF-8 JSON metadata. ``GoalMdp`` reads it with pigoal's own reader (``pigoal._native``),
so a file is accepted or refused, in the same words, by pigoal and by these environments.
"""

import json

import numpy as np

FORMAT = "pigoal-mdp/1"
#: The longest episode a world may set (pigoal's `world_file::MAX_STEPS`).
MAX_STEPS = 1_000_000

START_RULE = "uniform over the states where the commanded goal does not hold"


def _reader():
    """pigoal's world-file reader, the ``pigoal`` package's native extension. Imported when a
    world is read, so that ``write_mdp`` and ``ChaCha8`` need only NumPy."""
    try:
        from pigoal import _native
    except ImportError as error:
        raise ImportError(
            "pigoal_env reads world files with pigoal's own reader, the extension of the pigoal package: "
            "python3 -m pip install ./python, and import it from outside the source folder python/ "
            f"({error})") from None
    return _native


class GoalMdp:
    """The arrays of an export: observations, transitions, goal inputs and goal states.

    Raises ``ValueError`` with pigoal's one line (the file, the array and what the format
    has there) for a file that pigoal refuses: a wrong dtype or byte order, next states or
    goal states out of range, goals that are not finite or hold in every state, a
    ``max_steps`` outside 1..1,000,000, arrays that would inflate past pigoal's bound.
    """

    def __init__(self, path):
        arrays = _reader().read_world(str(path))
        self.metadata = json.loads(arrays.pop("metadata"))
        self.arrays = arrays
        self.observations = arrays["observations"]
        self.transitions = arrays["transitions"].astype(np.int64)
        self.goal_inputs = arrays["goal_inputs"]
        offsets = arrays["goal_state_offsets"].astype(np.int64)
        states = arrays["goal_states"].astype(np.int64)
        self._goal_states = [frozenset(states[offsets[g]:offsets[g + 1]].tolist()) for g in range(len(offsets) - 1)]
        self.train_goals = arrays["train_goals"].astype(np.int64)
        self.held_out_goals = arrays["held_out_goals"].astype(np.int64)
        self.max_steps = int(arrays["max_steps"])
        self.layout_seed = int(arrays["layout_seed"])
        self.num_states, self.num_actions = self.transitions.shape

    def goal_holds(self, goal, state):
        return state in self._goal_states[goal]

    def pool(self, name):
        goals = {"train": self.train_goals, "held-out": self.held_out_goals}.get(name)
        if goals is None:
            raise ValueError(f"unknown goal pool {name!r} (accepted: train, held-out)")
        if len(goals) == 0:
            raise ValueError(f"{self.metadata['env']} has no {name} goals")
        return goals


def write_mdp(
    path,
    observations,
    transitions,
    goal_inputs,
    goal_states,
    max_steps,
    held_out_goals=(),
    goal_labels=None,
    name="custom",
    layout_seed=0,
):
    """Writes a world in the ``pigoal-mdp/1`` format, after checking that pigoal can run it.

    - ``observations``: uint8 [S, H, W], every state's grey image (H and W at least 36 for
      pigoal's convolutional torso), or float32 [S, D], every state's vector (the MLP torso).
    - ``transitions``: integers [S, A], the next state of every state and action.
    - ``goal_inputs``: uint8 [G, H', W'] (image goals) or float32 [G, D] (vector goals).
    - ``goal_states``: G non-empty lists of state indices, where each goal holds; no goal may
      hold everywhere, so that every goal has a start.
    - ``max_steps``: T, the episode length limit.
    - ``held_out_goals``: goals never commanded in training, only in evaluation.

    Raises ``ValueError`` naming the first argument that cannot work and what is accepted.
    """
    observations = np.asarray(observations)
    image_observations = observations.dtype == np.uint8 and observations.ndim == 3
    vector_observations = observations.dtype == np.float32 and observations.ndim == 2
    if not (image_observations or vector_observations) or len(observations) == 0 or observations[0].size == 0:
        raise ValueError(f"observations: {observations.dtype} {observations.shape}, not uint8 [S, H, W] or "
                         "float32 [S, D] with S ≥ 1")
    if vector_observations and not np.isfinite(observations).all():
        raise ValueError("observations: vector observations must be finite")
    num_states = len(observations)
    transitions = np.asarray(transitions)
    if not np.issubdtype(transitions.dtype, np.integer) or transitions.ndim != 2 or transitions.shape[0] != num_states:
        raise ValueError(f"transitions: {transitions.dtype} {transitions.shape}, not integers [{num_states}, A]")
    if transitions.shape[1] == 0 or transitions.min() < 0 or transitions.max() >= num_states:
        raise ValueError(f"transitions: next states must lie in 0..{num_states - 1}, with at least one action")
    goal_inputs = np.asarray(goal_inputs)
    image_goals = goal_inputs.dtype == np.uint8 and goal_inputs.ndim == 3
    vector_goals = goal_inputs.dtype == np.float32 and goal_inputs.ndim == 2
    if not (image_goals or vector_goals) or len(goal_inputs) == 0:
        raise ValueError(f"goal_inputs: {goal_inputs.dtype} {goal_inputs.shape}, not uint8 [G, H, W] or float32 [G, D]")
    if vector_goals and not np.isfinite(goal_inputs).all():
        raise ValueError("goal_inputs: vector goals must be finite")
    num_goals = len(goal_inputs)
    if len(goal_states) != num_goals:
        raise ValueError(f"goal_states: {len(goal_states)} lists for {num_goals} goals")
    flat, offsets = [], [0]
    for goal, states in enumerate(goal_states):
        states = sorted({int(s) for s in states})
        if not states or states[0] < 0 or states[-1] >= num_states:
            raise ValueError(f"goal_states[{goal}]: {states} must be a non-empty list of states in 0..{num_states - 1}")
        if len(states) == num_states:
            raise ValueError(f"goal_states[{goal}]: the goal holds in every state, so it has no start")
        flat.extend(states)
        offsets.append(len(flat))
    if isinstance(max_steps, (bool, np.bool_)) or not isinstance(max_steps, (int, np.integer)) \
            or not 1 <= max_steps <= MAX_STEPS:
        raise ValueError(f"max_steps: {max_steps!r}, not an int from 1 to {MAX_STEPS}")
    listed = [int(g) for g in held_out_goals]
    twice = sorted({g for g in listed if listed.count(g) > 1})
    if twice:
        raise ValueError(f"held_out_goals: goal {twice[0]} is listed twice (accepted: each goal once)")
    held_out = sorted(listed)
    if held_out and (held_out[0] < 0 or held_out[-1] >= num_goals):
        raise ValueError(f"held_out_goals: {held_out} must be goals in 0..{num_goals - 1}")
    train = [g for g in range(num_goals) if g not in held_out]
    if not train:
        raise ValueError("held_out_goals: every goal is held out, none is left for training")
    labels = [f"goal {g}" for g in range(num_goals)] if goal_labels is None else [str(label) for label in goal_labels]
    if len(labels) != num_goals:
        raise ValueError(f"goal_labels: {len(labels)} labels for {num_goals} goals")
    metadata = {"format": FORMAT, "env": str(name), "preset": "file", "start_rule": START_RULE, "goal_labels": labels}
    np.savez(
        path,
        observations=np.ascontiguousarray(observations),
        transitions=transitions.astype(np.uint32),
        goal_inputs=np.ascontiguousarray(goal_inputs),
        goal_state_offsets=np.array(offsets, dtype=np.uint64),
        goal_states=np.array(flat, dtype=np.uint32),
        train_goals=np.array(train, dtype=np.uint32),
        held_out_goals=np.array(held_out, dtype=np.uint32),
        max_steps=np.uint64(max_steps),
        layout_seed=np.uint64(layout_seed),
        metadata=np.frombuffer(json.dumps(metadata).encode("utf-8"), dtype=np.uint8),
    )
