"""DQN LPOPL through Python against the native run: steps per second and curves.

    LPOPL_BIN=target/release/lpopl python python/benches/bench_model.py \
        [--steps 20000] [--map 0] [--tasks sequence] [--threads 1] [--out DIR]

Runs ``lpopl train`` (DQN LPOPL, the given task set and map) and then the same run
through :class:`lpopl.CraftEnv` with :class:`lpopl.LPOPL` (the features are the
environment's observations, the labels its ``info["labels"]``, the settings those
the native run wrote into its ``config.toml``), back to back, one after the
other. Prints each run's training steps per second (``summary.json``, tests
excluded) and wall time, their ratio, and whether the two ``curve.csv`` agree
number for number. Needs a release build of both the CLI and the package
(``pip install ./python`` builds it in release).
"""

import argparse
import csv
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import lpopl


def rows(path: Path):
    with open(path) as f:
        return [[float(x) for x in r] for r in list(csv.reader(f))[1:]]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--map", default="0")
    p.add_argument("--tasks", default="sequence")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="DQN threads of both runs [default: 1]")
    p.add_argument("--out", type=Path, default=None, help="keep the run folders here")
    args = p.parse_args()
    binary = os.environ.get("LPOPL_BIN", "target/release/lpopl")
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-model-"))
    native, py = out / "native", out / "python"

    t0 = time.perf_counter()
    subprocess.run(
        [binary, "train", "--tasks", args.tasks, "--map", args.map, "--seed", str(args.seed),
         "--steps", str(args.steps), "--threads", str(args.threads), "--quiet", "--fresh",
         "--out", str(native)],
        check=True,
    )
    native_wall = time.perf_counter() - t0

    config = lpopl.load_run(native).config
    env = lpopl.CraftEnv(map=int(args.map) if args.map.isdigit() else args.map, task=None,
                         tasks=args.tasks)
    tasks = [str(f) for f in lpopl.task_set(args.tasks)]
    optimal = lpopl.optimal_steps(int(args.map) if args.map.isdigit() else args.map, args.tasks)
    # The native run's settings (the feature divisor, threads, ...), the map aside.
    settings = {k: v for k, v in config.items() if k in ("train", "tabular", "hrl", "dqn")}
    model = lpopl.LPOPL(env, tasks, seed=args.seed, config=settings, optimal=optimal)
    t0 = time.perf_counter()
    model.learn(args.steps, out=py, progress=False, fresh=True)
    py_wall = time.perf_counter() - t0

    sn = json.loads((native / "summary.json").read_text())
    sp = json.loads((py / "summary.json").read_text())
    same = rows(native / "curve.csv") == rows(py / "curve.csv")
    print(f"DQN LPOPL, {args.tasks}, map {args.map}, {args.steps} steps, "
          f"{args.threads} thread(s), seed {args.seed}")
    print(f"native   {sn['steps_per_second']:8.1f} steps/s  wall {native_wall:7.1f} s")
    print(f"python   {sp['steps_per_second']:8.1f} steps/s  wall {py_wall:7.1f} s")
    print(f"ratio    {sp['steps_per_second'] / sn['steps_per_second']:8.3f} (python / native, "
          f"training steps per second); wall {native_wall / py_wall:.3f}")
    print(f"curves   {'identical' if same else 'DIFFERENT'}")
    print(f"folders  {out}")


if __name__ == "__main__":
    main()
