#!/usr/bin/env python3
"""The letter and zones worlds' benchmark tables: lpopl's evaluations (`lpopl eval
--json` outputs, one per training seed) beside the published numbers of
docs/data/published-letter.csv (with `--world zones`, docs/data/published-zones.csv,
whose magenta is lpopl's red).

    python3 docs/studies/letter_table.py [--world zones] [--runs RUN ... --] BENCH.json [MORE.json ...]

Per task: lpopl's success rate and mean steps of the successful episodes (means
over the given evaluations, one per training seed), the exact optimum's mean steps
over the same episodes and lpopl's excess over it, the lowest success of any one
seed, then each published method's success / steps (a task lpopl never satisfied
shows — for its steps). The zones world's steps are not the field's: its robot
crosses the plane in about 20 steps (docs/zones.md), so only the successes and
each method's steps against its own world compare. With --runs (the training run
folders), a line on their training steps and wall-clock time (summary.json).
"""
import csv
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
METHODS = ["DeepLTL", "GCRL-LTL", "LTL2Action"]
# Per world: the published file, and the published names of lpopl's propositions.
WORLDS = {
    "letter": ("published-letter.csv", {}),
    "zones": ("published-zones.csv", {"magenta": "red"}),
}


def published(world):
    name, rename = WORLDS[world]
    path = os.path.join(HERE, "..", "data", name)
    rows = csv.DictReader(line for line in open(path) if not line.startswith("#"))
    table = {}
    for r in rows:
        task = r["task"]
        for theirs, ours in rename.items():
            task = task.replace(theirs, ours)
        table.setdefault(task, {}).setdefault(r["method"], {})[r["metric"]] = r["value"]
    return table


def mean(xs):
    """The mean of the values that are there (None: none is)."""
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def main(paths, world="letter"):
    runs = [json.load(open(p)) for p in paths]
    pub = published(world)
    head = "| task | lpopl success / steps | optimum's steps | over the optimum | worst seed |"
    head += "".join(f" {m} |" for m in METHODS)
    print(head)
    print("|" + " --- |" * (5 + len(METHODS)))
    for i, task in enumerate(runs[0]["tasks"]):
        per = [r["tasks"][i] for r in runs]
        success = sum(t["success"] for t in per) / len(per)
        steps = mean(t["mean_steps"] for t in per)
        opt = mean(t["optimal_mean_steps"] for t in per)
        f = task["formula"]
        # lpopl prints a formula simplified; the published file keeps it as written.
        source = next((k for k in pub if k.replace(" ", "") == f.replace(" ", "")), None)
        others = ""
        for m in METHODS:
            v = pub.get(source, {}).get(m, {})
            others += f" {v['success']} / {v['mean_steps']} |" if v else " — |"
        shown = f.replace("|", "\\|")
        worst = min(t["success"] for t in per)
        if steps is None:
            print(f"| `{shown}` | {success:.3f} / — | — | — | {worst:.3f} |{others}")
            continue
        print(f"| `{shown}` | {success:.3f} / {steps:.1f} | {opt:.1f} | "
              f"{100 * (steps / opt - 1):+.1f} % | {worst:.3f} |{others}")
    violations = sum(r["falsified"] for r in runs)
    print(f"\n{len(runs)} training seed(s), {runs[0]['episodes']} episodes per task each; "
          f"{violations} episode(s) falsified their task.")


def training(dirs):
    """A line on the training runs in `dirs`: steps, seconds, steps a second."""
    s = [json.load(open(os.path.join(d, "summary.json"))) for d in dirs]
    secs = [x["seconds"] for x in s]
    rate = [x["steps_per_second"] for x in s]
    steps = sorted({x["steps"] for x in s})
    print(f"Training: {len(s)} run(s) of {', '.join(f'{n:,}' for n in steps)} steps, "
          f"{min(secs):.0f}–{max(secs):.0f} s of wall-clock each "
          f"({min(rate):.0f}–{max(rate):.0f} steps a second).")


if __name__ == "__main__":
    args = sys.argv[1:]
    world = "letter"
    if args[:1] == ["--world"] and len(args) > 1 and args[1] in WORLDS:
        world, args = args[1], args[2:]
    runs = []
    if args[:1] == ["--runs"]:
        end = args.index("--")
        runs, args = args[1:end], args[end + 1:]
    if not args:
        sys.exit(__doc__)
    main(args, world)
    if runs:
        training(runs)
