"""LTL tasks in a MuJoCo point maze: LPOPL-SAC from lpopl on Gymnasium-Robotics'
PointMaze, with regions of the maze as propositions.

    pip install ./python mujoco gymnasium-robotics
    python examples/mujoco_maze_tasks.py [--steps 50000] [--seed 0] [--out runs-mujoco]

The maze is Gymnasium-Robotics' ``PointMaze`` (a ball pushed by a 2-D force,
simulated by MuJoCo on the CPU) on a map of the U-maze's size, 5 x 5 cells with
one wall block in the middle, so that a ring of eight open cells leads round it
by two routes. The coordinates are the maze's own (cell centres at -1, 0 and 1,
``x`` right, ``y`` up). The ball starts in the top-left cell (-1, 1), moved by
up to 0.25 in x and y at random (the maze's reset noise). Three regions are
discs of radius 0.45, each wide enough to close the corridor it sits in:

- ``a`` at (1, -1), the bottom-right corner, opposite the start;
- ``b`` at (0, 1), the middle of the top corridor;
- ``c`` at (-1, 0), the middle of the left corridor.

The wrapper :class:`Regions` repeats each action for 5 MuJoCo steps (0.05 s;
the maze clips the ball's speed to 5 in x and in y, so a step moves it about
0.26 at most along each axis) and puts into ``info["labels"]`` the regions the
ball's centre was in at any of those 5 steps (about 0.05 apart along each axis,
so no disc is passed unseen). The observation is the maze's ``observation``
entry (position and velocity, 4 numbers; its goal entries are dropped: the
maze's own goal and reward are not used), flattened by Gymnasium's wrappers.
Episodes are cut at 100 steps.

Four tasks: a reach, two sequences and an avoidance (``a`` without passing
``b``, so by the left route, then back to ``c``). The fewest steps of a task are
not known here, so a test reports whether the task was satisfied and in how
many steps; the run folder's scores are the discounted rewards ``0.9^(t-1)``.

The run is a run folder ``OUT/mujoco/lpopl/map0/seed<s>`` (config, curve,
summary), so ``lpopl report`` and ``lpopl plot`` read it as they read the craft
world's.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

try:
    import gymnasium
    import numpy as np
    from gymnasium.wrappers import FilterObservation, FlattenObservation, TimeLimit
except ImportError as e:  # pragma: no cover - depends on the installation
    sys.exit(f"this example needs gymnasium and numpy ({e}): pip install gymnasium numpy")
try:
    import mujoco  # noqa: F401 - imported to say clearly when it is missing
    import gymnasium_robotics
except ImportError as e:  # pragma: no cover - depends on the installation
    sys.exit(
        f"this example needs MuJoCo and Gymnasium-Robotics ({e}): "
        "pip install mujoco gymnasium-robotics"
    )

import lpopl

gymnasium.register_envs(gymnasium_robotics)

# Formulas with a `# name` comment, as in a task file (the curve's column names).
TASKS = [
    "F a  # a",  # reach the far corner, by either route
    "F (b & F a)  # b-a",  # sequence: the top route
    "F (c & F a)  # c-a",  # sequence: the left route
    "!b U (a & F c)  # safe-a-c",  # avoidance: a, never in b before it, then c
]
FORMULAS = [t.split("#")[0].strip() for t in TASKS]

R, G = "r", "g"  # Gymnasium-Robotics' reset and goal cells
MAZE = [
    [1, 1, 1, 1, 1],
    [1, R, 0, 0, 1],
    [1, 0, 1, 0, 1],
    [1, 0, 0, G, 1],
    [1, 1, 1, 1, 1],
]
REGIONS = {"a": (1.0, -1.0), "b": (0.0, 1.0), "c": (-1.0, 0.0)}
RADIUS = 0.45
REPEAT = 5
MAX_STEPS = 100


class Regions(gymnasium.Wrapper):
    """Repeats each action ``repeat`` times and reports in ``info["labels"]`` the
    regions (discs of :data:`REGIONS`) the ball was in at any of those steps; the
    reward is 0 (the tasks give the reward)."""

    def __init__(self, env: gymnasium.Env, repeat: int = REPEAT) -> None:
        super().__init__(env)
        self.repeat = repeat

    def _here(self) -> set[str]:
        x, y = self.env.unwrapped.point_env.data.qpos[:2]
        return {n for n, (cx, cy) in REGIONS.items() if (x - cx) ** 2 + (y - cy) ** 2 <= RADIUS**2}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, "labels": frozenset(self._here())}

    def step(self, action):
        seen: set[str] = set()
        for _ in range(self.repeat):
            obs, _reward, terminated, truncated, info = self.env.step(action)
            seen |= self._here()
            if terminated or truncated:
                break
        return obs, 0.0, terminated, truncated, {**info, "labels": frozenset(seen)}


def make_env() -> gymnasium.Env:
    env = gymnasium.make(
        "PointMaze_UMaze-v3", maze_map=MAZE, continuing_task=True, max_episode_steps=None
    )
    env = FlattenObservation(FilterObservation(env, ["observation"]))
    return TimeLimit(Regions(env), MAX_STEPS)


def test(model: lpopl.LPOPL, env: gymnasium.Env, task: str, seed: int) -> tuple[bool, int]:
    """Runs ``task`` once with ``model.predict`` (the actor's mean) from a reset
    with ``seed``: whether it was satisfied, and after how many steps (else the
    steps run before it became false or the episode ended)."""
    f = lpopl.Formula(task)
    obs, info = env.reset(seed=seed)
    f = f.progress(info["labels"])
    for t in range(1, MAX_STEPS + 1):
        obs, _, terminated, truncated, info = env.step(model.predict(obs, f))
        f = f.progress(info["labels"])
        if f.is_true or f.is_false or terminated or truncated:
            return f.is_true, t
    return False, MAX_STEPS


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="\n".join(__doc__.split("\n")[5:]),
    )
    p.add_argument("--steps", type=int, default=50_000, help="training steps [default: 50000]")
    p.add_argument("--seed", type=int, default=0, help="the run's seed [default: 0]")
    p.add_argument("--tests", type=int, default=10,
                   help="test episodes per task after training [default: 10]")
    p.add_argument("--test-every", type=int, default=2000,
                   help="the run's test points, every this many steps [default: 2000]")
    p.add_argument("--out", type=Path, default=Path("runs-mujoco"), help="[default: runs-mujoco]")
    args = p.parse_args()

    env = make_env()
    # The speed of the environment alone (random actions), so the budget can be judged.
    env.reset(seed=args.seed)
    t0, n = time.perf_counter(), 500
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    print(f"environment alone: {n / (time.perf_counter() - t0):.0f} steps/s (random actions)")

    config = {"train": {"test_every": args.test_every, "test_steps": MAX_STEPS}}
    model = lpopl.LPOPL(make_env(), TASKS, learner="sac", seed=args.seed, config=config)
    print(f"{len(model.subtasks)} sub-tasks: {', '.join(model.subtasks)}")
    out = args.out / "mujoco" / "lpopl" / "map0" / f"seed{args.seed}"
    t0 = time.perf_counter()
    model.learn(args.steps, out=out, progress=True, save=True)
    wall = time.perf_counter() - t0
    run = lpopl.load_run(out)
    print(f"trained {args.steps} steps in {wall:.0f} s ({run.summary['steps_per_second']:.0f} "
          f"steps/s, {out}); final mean score {run.summary['final_score']:.3f}")

    print(f"tests: {args.tests} episodes per task, seeds 1000..{1000 + args.tests - 1}")
    print("task | satisfied | steps (median of satisfied) | steps (all satisfied)")
    for name, task in zip(TASKS, FORMULAS):
        results = [test(model, env, task, 1000 + i) for i in range(args.tests)]
        steps = sorted(t for ok, t in results if ok)
        median = f"{np.median(steps):.0f}" if steps else "-"
        print(f"{task} | {len(steps)}/{args.tests} | {median} | {steps}")


if __name__ == "__main__":
    main()
