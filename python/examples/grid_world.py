"""A world of your own for pigoal, built in Python: a 6x6 grid room, written as a
``pigoal-mdp/1`` file that every pigoal command reads as ``--env file:grid.npz``.

    python3 python/examples/grid_world.py grid.npz [--vectors]
    pigoal env check --env file:grid.npz
    pigoal train --env file:grid.npz --method pi-goal --steps 5000 --out runs/grid

The agent sees a 36x36 grey image with its cell lit; it moves up, down, left or right (walls
stop it). A goal is an image of one lit cell, which the agent has to recognise as a place
it can be: pigoal's agents are never told which cells are goals, nor how many there are.
Ten cells are goals, two of them held out of training to test generalisation. With
``--vectors`` the observations and the goals are the cells' coordinates instead, two floats
in [0, 1] each, and pigoal's agents read them with their MLP torso.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from pigoal_env import write_mdp  # noqa: E402

SIDE = 6  # cells per row and column
CELL = 6  # pixels per cell: 36x36 images, the smallest pigoal's convolutional torso takes
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # up, down, left, right
GOAL_CELLS = [(0, 0), (0, 5), (5, 0), (5, 5), (2, 3), (3, 1), (1, 2), (4, 4), (0, 3), (5, 2)]
HELD_OUT = [8, 9]  # the last two goals are commanded only in evaluation


def render(row, col):
    """The room with cell (row, col) lit."""
    image = np.zeros((SIDE * CELL, SIDE * CELL), dtype=np.uint8)
    image[row * CELL:(row + 1) * CELL, col * CELL:(col + 1) * CELL] = 255
    return image


def coordinates(row, col):
    """Cell (row, col) as a vector: its row and column scaled to [0, 1]."""
    return np.array([row, col], dtype=np.float32) / (SIDE - 1)


def grid_world(vectors=False):
    """The arrays ``write_mdp`` takes: observations, transitions, goal inputs, goal states."""
    show = coordinates if vectors else render
    cells = [(row, col) for row in range(SIDE) for col in range(SIDE)]
    observations = np.stack([show(row, col) for row, col in cells])
    transitions = np.array(
        [
            [min(max(row + dr, 0), SIDE - 1) * SIDE + min(max(col + dc, 0), SIDE - 1) for dr, dc in MOVES]
            for row, col in cells
        ]
    )
    goal_inputs = np.stack([show(row, col) for row, col in GOAL_CELLS])
    goal_states = [[row * SIDE + col] for row, col in GOAL_CELLS]
    labels = [f"cell ({row}, {col})" for row, col in GOAL_CELLS]
    return observations, transitions, goal_inputs, goal_states, labels


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="the .npz file to write")
    parser.add_argument("--vectors", action="store_true", help="cells as coordinates, not images")
    args = parser.parse_args()
    observations, transitions, goal_inputs, goal_states, labels = grid_world(args.vectors)
    write_mdp(
        args.out,
        observations,
        transitions,
        goal_inputs,
        goal_states,
        max_steps=20,
        held_out_goals=HELD_OUT,
        goal_labels=labels,
        name="grid-room",
    )
    print(f"wrote {args.out}: {len(observations)} states, {len(goal_inputs)} goals ({len(HELD_OUT)} held out)")


if __name__ == "__main__":
    main()
