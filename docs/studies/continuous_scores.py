#!/usr/bin/env python3
"""The continuous studies' final scores, measured against the optimum and against
the reference, whichever of them a run was normalised by.

Usage: python3 docs/studies/continuous_scores.py OUT [LPOPL]

OUT is a study's folder (OUT/SET/ALGO/mapM/seedS, every task set found there),
LPOPL the binary (default target/release/lpopl). For each task and layout,
`lpopl zones reference --json` gives the reference (full speed from the first step
along the shortest chain of zones: a bound no run reaches) and the optimum (the
fewest steps of any run, proven by `lpopl::env::zones::optimum`; where its bounds
do not meet, the best run found). A run's summary.json names the steps its scores
were divided by (`optimal_steps`): runs of lpopl before the optimum was built
were scored against the reference, later ones against the optimum. A test's
discounted reward is its score times γ^(that − 1), and is divided here by each
value in turn. Prints, per task set and layout and overall, the median over runs
of the mean final score both ways, its range against the optimum, and how many
steps after the optimum each satisfied task of the last test was reached.
"""
import csv
import json
import math
import os
import re
import statistics
import subprocess
import sys

NAMES = {"lpopl": "LPOPL-SAC", "dqn-l": "SAC-L"}


def references(lpopl, tasks, layout, cache={}):
    """`lpopl zones reference --json` of a task set on a layout (cached)."""
    if (tasks, layout) not in cache:
        got = subprocess.run(
            [lpopl, "zones", "reference", "--tasks", tasks, "--layout", str(layout), "--json"],
            check=True, capture_output=True, text=True).stdout
        cache[tasks, layout] = json.loads(got)
    return cache[tasks, layout]


def best_steps(t):
    """The steps of a task's optimum (the best run known where not exact)."""
    return t["optimum_steps"] if t["optimum_steps"] is not None else t["optimum_upper"]


def rescaled(run, ref, against="optimum"):
    """[(step, [score of each task])] of a finished run's curve.csv, each score
    against `against` ("optimum" or "reference"); None for an unfinished run."""
    path = os.path.join(run, "summary.json")
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as fh:
        used = json.load(fh)["optimal_steps"]
    gamma = ref["gamma"]
    value = lambda steps: 0.0 if steps is None else gamma ** max(steps - 1, 0)  # noqa: E731
    scale = []
    for u, t in zip(used, ref["tasks"]):
        target = value(best_steps(t) if against == "optimum" else t["steps"])
        scale.append(value(u) / target if target > 0 else 0.0)
    with open(os.path.join(run, "curve.csv"), encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh) if r]
    head = rows[0]
    n = head.index("mean") - 1
    return [(int(r[0]), [float(x) * k for x, k in zip(r[1:1 + n], scale)]) for r in rows[1:]]


def runs(out):
    """(tasks, algo, layout, run folder) of every run under OUT."""
    for tasks in sorted(os.listdir(out)):
        root = os.path.join(out, tasks)
        if not os.path.isdir(root):
            continue
        for algo in sorted(os.listdir(root)):
            for lay in sorted(os.listdir(os.path.join(root, algo))):
                m = re.fullmatch(r"map(\d+)", lay)
                if m:
                    for seed in sorted(os.listdir(os.path.join(root, algo, lay))):
                        yield tasks, algo, int(m.group(1)), os.path.join(root, algo, lay, seed)


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    lpopl = sys.argv[2] if len(sys.argv) > 2 else "target/release/lpopl"
    rows = []
    for tasks, algo, layout, run in runs(out):
        ref = references(lpopl, tasks, layout)
        opt, rf = rescaled(run, ref, "optimum"), rescaled(run, ref, "reference")
        if opt is None:
            continue
        last = opt[-1][1]
        gamma = ref["gamma"]
        behind = [round(math.log(s) / math.log(gamma)) for s in last if s > 0]
        rows.append((tasks, algo, layout, statistics.mean(rf[-1][1]), statistics.mean(last),
                     behind, opt[-1][0]))
    print("| tasks | layout | algorithm | runs | steps | final score against the optimum: median "
          "| lowest | highest | against the reference: median "
          "| steps after the optimum, satisfied tasks: median (range) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for tasks in sorted({r[0] for r in rows}):
        layouts = sorted({r[2] for r in rows if r[0] == tasks})
        for layout in layouts + (["all"] if len(layouts) > 1 else []):
            for algo in ("lpopl", "dqn-l"):
                sel = [r for r in rows
                       if r[0] == tasks and r[1] == algo and layout in (r[2], "all")]
                if not sel:
                    continue
                opt = [r[4] for r in sel]
                beh = [b for r in sel for b in r[5]]
                spread = (f"{statistics.median(beh):g} ({min(beh)} to {max(beh)})"
                          if beh else "-")
                where = f"layout {layout}" if layout != "all" else "all layouts"
                steps = "/".join(sorted({str(r[6]) for r in sel}))
                print(f"| {tasks} | {where} | {NAMES.get(algo, algo)} | {len(sel)} | {steps} "
                      f"| {statistics.median(opt):.3f} | {min(opt):.3f} | {max(opt):.3f} "
                      f"| {statistics.median(r[3] for r in sel):.3f} | {spread} |")


if __name__ == "__main__":
    main()
