"""The shipped zones agent composing held-out tasks through Python, against the CLI.

    python python/benches/bench_compose_zones.py [--episodes 10] [--first 100]
        [--rollouts 1] [--depth 3] [--tasks tasks/zones-bench.ltl] [--cli]

Loads ``models/zones`` (LPOPL-SAC, 20 sub-tasks) on :class:`lpopl.ZonesEnv` with
the lidar features and runs each task of ``--tasks`` (none of the agent's own)
once on each of the layouts ``field:FIRST`` … ``field:FIRST+EPISODES-1``, every
action composed by :meth:`lpopl.LPOPL.predict` (rollouts in copies of the
environment, ``--rollouts`` per option, ``--depth`` options ahead), at most 100
steps. Prints per task the episodes that satisfied it, falsified it or had no
plan, and the mean steps of those satisfied. With ``--cli``, ``$LPOPL_BIN eval
--load models/zones --map field:N --tasks ...`` runs the same episodes with the
same planner (``--depth``, ``--leaf-steps 0 --interrupt-every 0 --waypoints off``:
the rollout planner as Python runs it) for comparison. Run from the repository's
root with the package built in release.
"""

import argparse
import os
import re
import subprocess
import time
from pathlib import Path

import lpopl

ROOT = Path(__file__).resolve().parents[2]


def read_tasks(path: Path) -> list[str]:
    out = []
    for line in path.read_text().splitlines():
        f = line.split("#")[0].strip()
        if f:
            out.append(f)
    return out


def python_episodes(tasks, layouts, rollouts, depth):
    """Per task: (satisfied, falsified, no plan, steps of the satisfied)."""
    model, out = None, []
    for task in tasks:
        sat = fals = none = steps = 0
        for layout in layouts:
            env = lpopl.ZonesEnv(layout=layout, task=task, observation="lidar",
                                 max_episode_steps=100)
            if model is None:
                model = lpopl.LPOPL.load(ROOT / "models" / "zones", env=env)
            obs, info = env.reset(seed=0)
            model.new_episode()
            reward, done = 0.0, False
            try:
                while not done:
                    a = model.predict(obs, info["formula"], info, env=env,
                                      rollouts=rollouts, depth=depth)
                    obs, reward, terminated, truncated, info = env.step(a)
                    done = terminated or truncated
            except KeyError:
                none += 1
            if reward > 0:
                sat += 1
                steps += env.elapsed_steps
            fals += bool(info["formula"].is_false)
        out.append((sat, fals, none, steps))
    return out


def cli_episodes(tasks_file, n_tasks, layouts, depth):
    """The same per task from ``lpopl eval`` on each layout."""
    binary = os.environ.get("LPOPL_BIN", str(ROOT / "target" / "release" / "lpopl"))
    out = [[0, 0, 0, 0] for _ in range(n_tasks)]
    row = re.compile(r"^\s*(\d+)\s+(\S+)\s+(\S+)\s+(\d+|-)\s")
    for layout in layouts:
        text = subprocess.run(
            [binary, "eval", "--load", str(ROOT / "models" / "zones"), "--map", layout,
             "--tasks", str(tasks_file), "--episodes", "1", "--depth", str(depth),
             "--leaf-steps", "0", "--interrupt-every", "0", "--waypoints", "off"],
            check=True, capture_output=True, text=True,
        ).stdout
        for line in text.splitlines():
            m = row.match(line)
            if not m:
                continue
            t, outcome, steps = int(m.group(1)), m.group(3), m.group(4)
            if outcome == "satisfied":
                out[t][0] += 1
                out[t][3] += int(steps)
            elif outcome == "falsified":
                out[t][1] += 1
            elif outcome == "no-plan":
                out[t][2] += 1
    return out


def show(name, tasks, results, n, seconds):
    print(f"{name} ({seconds:.1f} s)")
    total = [0, 0, 0]
    for task, (sat, fals, none, steps) in zip(tasks, results):
        mean = f"{steps / sat:.1f}" if sat else "-"
        print(f"  {sat:3}/{n} satisfied, {fals} falsified, {none} no plan, mean steps {mean}:  {task}")
        total = [total[0] + sat, total[1] + fals, total[2] + none]
    print(f"  all: {total[0]}/{n * len(tasks)} satisfied, {total[1]} falsified, {total[2]} no plan")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--first", type=int, default=100)
    p.add_argument("--rollouts", type=int, default=1)
    p.add_argument("--depth", type=int, default=3)
    p.add_argument("--tasks", type=Path, default=ROOT / "tasks" / "zones-bench.ltl")
    p.add_argument("--cli", action="store_true")
    a = p.parse_args()
    tasks = read_tasks(a.tasks)
    layouts = [f"field:{a.first + e}" for e in range(a.episodes)]
    t = time.perf_counter()
    results = python_episodes(tasks, layouts, a.rollouts, a.depth)
    show("python", tasks, results, a.episodes, time.perf_counter() - t)
    if a.cli:
        t = time.perf_counter()
        results = cli_episodes(a.tasks, len(tasks), layouts, a.depth)
        show("lpopl eval", tasks, results, a.episodes, time.perf_counter() - t)


if __name__ == "__main__":
    main()
