"""PI-Goal on a Gymnasium environment of your own: a 6x6 room where the agent is a lit cell and
the goal is another, given as an image (or, with ``--vector-goal``, as the goal cell's two
coordinates in a float vector; with ``--vector-observation`` the agent sees its own cell's
coordinates so too, and learns with the MLP torso; with ``--colour`` the images are RGB, the
agent's cell red and a goal's cell green).

    python3 -m pip install ./python
    python3 python/examples/lit_room.py --steps 10000

The environment follows pigoal's contract (``pigoal.contract``): ``Discrete`` actions, a ``Dict``
observation of ``"observation"`` and ``"goal"``, and ``info["is_success"]`` on the step that
reaches the goal. The agent is never told which cells are goals: it learns the goal states from
the observations where ``is_success`` was true.
"""

import argparse

import gymnasium
import numpy as np
from gymnasium import spaces

SIDE = 6  # cells per row and column
CELL = 6  # pixels per cell: 36x36 images, the smallest pigoal's convolutional torso takes
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # up, down, left, right
GOAL_CELLS = [(0, 0), (0, 5), (5, 0), (5, 5)]


def render(row: int, col: int, channel: int | None = None) -> np.ndarray:
    """The room with cell (row, col) lit: grey, or in RGB channel ``channel`` alone."""
    shape = (SIDE * CELL, SIDE * CELL) if channel is None else (SIDE * CELL, SIDE * CELL, 3)
    image = np.zeros(shape, dtype=np.uint8)
    cell = image[row * CELL:(row + 1) * CELL, col * CELL:(col + 1) * CELL]
    if channel is None:
        cell[...] = 255
    else:
        cell[..., channel] = 255
    return image


class LitRoom(gymnasium.Env):
    """Reach the commanded corner of a 6x6 room within ``max_steps`` moves."""

    def __init__(self, max_steps: int = 20, vector_goal: bool = False, vector_observation: bool = False,
                 colour: bool = False):
        self.max_steps = max_steps
        self.vector_goal = vector_goal
        self.vector_observation = vector_observation
        self.colour = colour
        side = SIDE * CELL
        image = spaces.Box(0, 255, (side, side, 3) if colour else (side, side), np.uint8)
        cell = spaces.Box(0.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict({"observation": cell if vector_observation else image,
                                              "goal": cell if vector_goal else image})
        self.action_space = spaces.Discrete(len(MOVES))

    def _observation(self):
        def show(cell, as_vector, channel):
            if as_vector:
                return np.array(cell, dtype=np.float32) / (SIDE - 1)
            return render(*cell, channel if self.colour else None)
        return {"observation": show(self.position, self.vector_observation, 0),
                "goal": show(self.goal, self.vector_goal, 1)}

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.goal = GOAL_CELLS[self.np_random.integers(len(GOAL_CELLS))]
        self.position = (int(self.np_random.integers(SIDE)), int(self.np_random.integers(SIDE)))
        while self.position == self.goal:
            self.position = (int(self.np_random.integers(SIDE)), int(self.np_random.integers(SIDE)))
        self.steps = 0
        return self._observation(), {}

    def step(self, action):
        row, col = self.position
        d_row, d_col = MOVES[int(action)]
        self.position = (min(max(row + d_row, 0), SIDE - 1), min(max(col + d_col, 0), SIDE - 1))
        self.steps += 1
        success = self.position == self.goal
        return self._observation(), float(success), success, self.steps >= self.max_steps, {"is_success": success}


def main():
    import pigoal

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="pi-goal", choices=pigoal.METHODS)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vector-goal", action="store_true")
    parser.add_argument("--vector-observation", action="store_true")
    parser.add_argument("--colour", action="store_true")
    args = parser.parse_args()
    forms = {"vector_goal": args.vector_goal, "vector_observation": args.vector_observation, "colour": args.colour}
    model = pigoal.make(args.method, LitRoom(**forms), seed=args.seed).learn(args.steps)
    rate = pigoal.evaluate(model, LitRoom(**forms), n_episodes=100, seed=1)
    print(f"{args.method}: greedy success {rate:.2f} over 100 episodes")


if __name__ == "__main__":
    main()
