"""DQN LPOPL through Python against the native run: steps per second and curves.

    python python/benches/bench_model.py [--steps 20000] [--map 0] [--tasks sequence]
        [--threads 1] [--repeats 3] [--cli] [--out DIR]

Runs DQN LPOPL on the native craft world (``lpopl.train``, the library's own
environment, in this process; with ``--cli``, ``$LPOPL_BIN train`` instead) and
then the same run through :class:`lpopl.CraftEnv` with :class:`lpopl.LPOPL` (the
features are the environment's observations, the labels its ``info["labels"]``,
the settings those the native run wrote into its ``config.toml``), back to back,
``--repeats`` pairs. Prints each run's training steps per second (``summary.json``,
tests excluded), each pair's ratio and their median, and whether the two
``curve.csv`` agree number for number. Run it with ``OPENBLAS_NUM_THREADS=1``:
numpy's OpenBLAS threads otherwise wake up on a 2-core machine and take CPU from
the run. Needs the package built in release (``pip install ./python``).
"""

import argparse
import csv
import json
import os
import subprocess
import tempfile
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
    p.add_argument("--repeats", type=int, default=3, help="pairs of runs [default: 3]")
    p.add_argument("--cli", action="store_true", help="the native run by $LPOPL_BIN train")
    p.add_argument("--out", type=Path, default=None, help="keep the run folders here")
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-model-"))
    native, py = out / "native", out / "python"
    where = int(args.map) if args.map.isdigit() else args.map
    print(f"DQN LPOPL, {args.tasks}, map {args.map}, {args.steps} steps, "
          f"{args.threads} thread(s), seed {args.seed}")
    ratios = []
    for r in range(args.repeats):
        if args.cli:
            binary = os.environ.get("LPOPL_BIN", "target/release/lpopl")
            subprocess.run(
                [binary, "train", "--tasks", args.tasks, "--map", args.map, "--seed",
                 str(args.seed), "--steps", str(args.steps), "--threads", str(args.threads),
                 "--quiet", "--fresh", "--out", str(native)],
                check=True,
            )
        else:
            lpopl.train(tasks=args.tasks, map=where, seed=args.seed, steps=args.steps,
                        threads=args.threads, out=native, fresh=True, progress=False)
        config = lpopl.load_run(native).config
        env = lpopl.CraftEnv(map=where, task=None, tasks=args.tasks)
        tasks = [str(f) for f in lpopl.task_set(args.tasks)]
        optimal = lpopl.optimal_steps(where, args.tasks)
        # The native run's settings (the feature divisor, threads, ...), the map aside.
        settings = {k: v for k, v in config.items() if k in ("train", "tabular", "hrl", "dqn")}
        model = lpopl.LPOPL(env, tasks, seed=args.seed, config=settings, optimal=optimal)
        model.learn(args.steps, out=py, progress=False, fresh=True)
        sn = json.loads((native / "summary.json").read_text())["steps_per_second"]
        sp = json.loads((py / "summary.json").read_text())["steps_per_second"]
        same = rows(native / "curve.csv") == rows(py / "curve.csv")
        ratios.append(sp / sn)
        print(f"pair {r}: native {sn:7.1f} steps/s, python {sp:7.1f} steps/s, ratio "
              f"{sp / sn:.3f}, curves {'identical' if same else 'DIFFERENT'}", flush=True)
    ratios.sort()
    print(f"median ratio {ratios[len(ratios) // 2]:.3f} (python / native, training steps "
          f"per second; range {ratios[0]:.3f}-{ratios[-1]:.3f}); folders {out}")


if __name__ == "__main__":
    main()
