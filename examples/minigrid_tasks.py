"""LTL tasks on MiniGrid: DQN LPOPL and HRL-L from lpopl on a room of MiniGrid's
objects, with a labelling function written here.

    pip install ./python minigrid
    python examples/minigrid_tasks.py [--steps 50000] [--seeds 0,1,2] [--out runs-minigrid]
    lpopl plot runs-minigrid -o docs/minigrid.png

The room (8 x 8 with its walls) holds a yellow key, a red ball, a blue box and the
green goal; a band of red floor (MiniGrid's ``Floor``) stands between the start
and the key. The labelling function reports ``key``, ``ball`` or ``box`` while the
agent faces that object (the cell in front of it), ``goal`` on the goal cell (where
MiniGrid ends the episode) and ``hazard`` on red floor. The agent turns left, turns
right or moves forward (MiniGrid's first three actions). The features are the
fully observable grid (``FullyObsWrapper`` + ``ImgObsWrapper``: object, colour
and state of every cell, 192 numbers, divided by 10); HRL-L's meta-controller
reads the agent's cell and direction as its state. The DQN learning rate is 1e-3:
with the paper's 1e-4, DQN LPOPL had learned one task of six after 30 000 steps
(seed 0), with 1e-3 five.

Six tasks over five propositions, in the paper's three kinds: sequences, an
interleaving, and a safety task (reach the key without stepping on red floor).
The fewest steps of every task are found by breadth-first search over (cell,
direction, progressed task), so the scores are normalised as in the paper.

Each run is a run folder ``OUT/minigrid/<algo>/map0/seed<s>`` (config, curve,
summary), so ``lpopl report`` and ``lpopl plot`` read them as they read the craft
world's.
"""

from __future__ import annotations

import argparse
from collections import deque
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Box, Floor, Goal, Key
from minigrid.minigrid_env import MiniGridEnv
from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper

import lpopl

# Formulas with a `# name` comment, as in a task file (the curve's column names).
TASKS = [
    "F key  # key",  # sequence
    "F (key & F ball)  # key-ball",  # sequence
    "F (ball & F box)  # ball-box",  # sequence
    "F key & F box  # key+box",  # interleaving
    "F (box & F goal)  # box-goal",  # sequence, ended by the goal
    "!hazard U key  # safe-key",  # safety: the key, never on red floor before it
]
FORMULAS = [t.split("#")[0].strip() for t in TASKS]


class ObjectRoom(MiniGridEnv):
    """A fixed room of MiniGrid objects (see the module's comment)."""

    def __init__(self, max_steps: int = 100, **kwargs):
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: "follow the LTL task"),
            width=8,
            height=8,
            max_steps=max_steps,
            see_through_walls=True,
            **kwargs,
        )

    def _gen_grid(self, width, height):
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        self.grid.set(6, 1, Key("yellow"))
        self.grid.set(1, 6, Ball("red"))
        self.grid.set(6, 6, Box("blue"))
        self.grid.set(4, 6, Goal())
        for y in range(1, 5):
            self.grid.set(4, y, Floor("red"))
        self.agent_pos = (1, 1)
        self.agent_dir = 0
        self.mission = "follow the LTL task"


class TurnOrForward(gymnasium.ActionWrapper):
    """MiniGrid's first three actions only: turn left, turn right, forward."""

    def __init__(self, env):
        super().__init__(env)
        self.action_space = spaces.Discrete(3)

    def action(self, action):
        return int(action)


def make_env() -> gymnasium.Env:
    return TurnOrForward(ImgObsWrapper(FullyObsWrapper(ObjectRoom())))


def labels_of(room: MiniGridEnv) -> frozenset[str]:
    """The propositions true in the room's current state."""
    out = set()
    front = room.grid.get(*room.front_pos)
    if front is not None and front.type in ("key", "ball", "box"):
        out.add(front.type)
    here = room.grid.get(*room.agent_pos)
    if here is not None and here.type == "goal":
        out.add("goal")
    if here is not None and here.type == "floor" and here.color == "red":
        out.add("hazard")
    return frozenset(out)


AGENT = 10  # minigrid.core.constants.OBJECT_TO_IDX["agent"]


def labels(obs: np.ndarray, info: dict) -> frozenset[str]:
    """The labelling function, from the fully observable grid alone: the agent's
    cell and direction, then what is in front of it and under it."""
    x, y, d = agent_of(obs)
    dx, dy = [(1, 0), (0, 1), (-1, 0), (0, -1)][d]
    front = obs[x + dx, y + dy, 0]
    out = set()
    names = {5: "key", 6: "ball", 7: "box"}  # OBJECT_TO_IDX
    if front in names:
        out.add(names[front])
    if (x, y) == (4, 6):
        out.add("goal")
    if x == 4 and 1 <= y <= 4:
        out.add("hazard")
    return frozenset(out)


def agent_of(obs: np.ndarray) -> tuple[int, int, int]:
    xs, ys = np.nonzero(obs[:, :, 0] == AGENT)
    x, y = int(xs[0]), int(ys[0])
    return x, y, int(obs[x, y, 2])


def state(obs: np.ndarray, info: dict) -> int:
    x, y, d = agent_of(obs)
    return (x * 8 + y) * 4 + d


def optimal_steps(task: str) -> int | None:
    """The fewest steps that satisfy ``task`` from the start, by breadth-first
    search over (cell, direction, progressed task) with the room's own dynamics."""
    env = ObjectRoom()
    env.reset(seed=0)
    start = (tuple(env.agent_pos), env.agent_dir)
    f0 = lpopl.Formula(task).progress(labels_of(env))
    todo = deque([(start, f0, 0)])
    seen = {(start, f0)}
    while todo:
        (pos, d), f, n = todo.popleft()
        for a in range(3):
            env.agent_pos, env.agent_dir = pos, d
            env.step_count = 0
            env.step(a)
            g = f.progress(labels_of(env))
            if g.is_true:
                return n + 1
            nxt = (tuple(env.agent_pos), env.agent_dir)
            here = env.grid.get(*env.agent_pos)
            if g.is_false or (nxt, g) in seen or (here is not None and here.type == "goal"):
                continue
            seen.add((nxt, g))
            todo.append((nxt, g, n + 1))
    return None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=50_000)
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--algos", default="lpopl,hrl-l")
    p.add_argument("--out", type=Path, default=Path("runs-minigrid"))
    args = p.parse_args()
    optimal = [optimal_steps(t) for t in FORMULAS]
    print("optimal steps:", dict(zip(FORMULAS, optimal)))
    config = {
        "dqn": {"feature_divisor": 10.0, "bank": {"lr": 1e-3}},
        "train": {"test_every": 500, "test_steps": 100},
    }
    classes = {"lpopl": lpopl.LPOPL, "hrl-l": lpopl.HRLL, "hrl-e": lpopl.HRLE, "dqn-l": lpopl.DQNL}
    for algo in args.algos.split(","):
        for seed in [int(s) for s in args.seeds.split(",")]:
            out = args.out / "minigrid" / algo / "map0" / f"seed{seed}"
            model = classes[algo](
                make_env(), TASKS, labels=labels, state=state, seed=seed,
                config=config, optimal=optimal,
            )
            model.learn(args.steps, out=out, progress=True)
            run = lpopl.load_run(out)
            print(f"{algo} seed {seed}: final {run.summary['final_score']:.3f}, "
                  f"steps to 1.0 {run.summary['steps_to_1']}, "
                  f"{run.summary['steps_per_second']:.0f} steps/s ({out})")


if __name__ == "__main__":
    main()
