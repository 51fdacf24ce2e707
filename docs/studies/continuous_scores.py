#!/usr/bin/env python3
"""The continuous study's final scores measured twice: against the reference the
runs were normalised by (an unreachable bound: full speed from the first step,
straight along the shortest chain of zones) and against the pursuit controller
of `lpopl zones reference` (a trajectory the world really produces, so a bound
from the other side: the optimum is at least as good).

Usage: python3 docs/studies/continuous_pursuit.py OUT [LPOPL]

OUT is the study's folder (as for continuous_figure.py: OUT/SET/ALGO/mapM/seedS,
every task set found there), LPOPL the binary (default target/release/lpopl). A run's final test gives each task's score s
against the reference value R; against the pursuit value P the same test scores
s * R / P. Prints, per layout and overall, the median over runs of the mean final
score both ways, and per task how many steps the run's test took beyond the
pursuit's (a satisfied task's steps come back from its score: s = γ^(t−T)).
"""
import csv
import json
import math
import os
import re
import statistics
import subprocess
import sys


def main():
    out = sys.argv[1]
    lpopl = sys.argv[2] if len(sys.argv) > 2 else "target/release/lpopl"
    refs = {}
    rows = []
    for tasks in sorted(os.listdir(out)):
        root = os.path.join(out, tasks)
        if not os.path.isdir(root):
            continue
        for algo in sorted(os.listdir(root)):
            for lay in sorted(os.listdir(os.path.join(root, algo))):
                m = re.fullmatch(r"map(\d+)", lay)
                if not m:
                    continue
                layout = m.group(1)
                if (tasks, layout) not in refs:
                    got = subprocess.run(
                        [lpopl, "zones", "reference", "--tasks", tasks,
                         "--layout", layout, "--json"],
                        check=True, capture_output=True, text=True).stdout
                    refs[tasks, layout] = json.loads(got)
                ref = refs[tasks, layout]
                for seed in sorted(os.listdir(os.path.join(root, algo, lay))):
                    run = os.path.join(root, algo, lay, seed)
                    if os.path.exists(os.path.join(run, "summary.json")):
                        rows.append((tasks, algo, layout, *final(run, ref)))
    print("| tasks | layout | algorithm | runs | final score against the reference: median "
          "| against the pursuit controller: median | lowest | highest "
          "| steps beyond the pursuit's, satisfied tasks: median (range) |")
    print("|---|---|---|---|---|---|---|---|---|")
    names = {"lpopl": "LPOPL-SAC", "dqn-l": "SAC-L"}
    for tasks in sorted({r[0] for r in rows}):
        layouts = sorted({r[2] for r in rows if r[0] == tasks})
        for layout in layouts + (["all"] if len(layouts) > 1 else []):
            for algo in ("lpopl", "dqn-l"):
                sel = [r for r in rows
                       if r[0] == tasks and r[1] == algo and layout in (r[2], "all")]
                if not sel:
                    continue
                pur = [r[4] for r in sel]
                beh = [b for r in sel for b in r[5]]
                spread = (f"{statistics.median(beh):g} ({min(beh)} to {max(beh)})"
                          if beh else "-")
                where = f"layout {layout}" if layout != "all" else "all layouts"
                print(f"| {tasks} | {where} | {names.get(algo, algo)} | {len(sel)} "
                      f"| {statistics.median(r[3] for r in sel):.3f} "
                      f"| {statistics.median(pur):.3f} | {min(pur):.3f} | {max(pur):.3f} "
                      f"| {spread} |")


def final(run, ref):
    """The run's last test: its mean score against the reference, against the
    pursuit, and each satisfied task's steps beyond the pursuit's."""
    gamma = ref["gamma"]
    with open(os.path.join(run, "curve.csv"), encoding="utf-8") as fh:
        table = [r for r in csv.reader(fh) if r]
    last = [float(x) for x in table[-1][1:-1]]
    against_ref, against_pursuit, behind = [], [], []
    for s, t in zip(last, ref["tasks"]):
        r, p = t["value"], t["pursuit_value"]
        against_ref.append(s)
        against_pursuit.append(s * r / p if p > 0 else 0.0)
        if s > 0 and t["pursuit_steps"] is not None and t["steps"] is not None:
            steps = t["steps"] + round(math.log(s) / math.log(gamma))
            behind.append(steps - t["pursuit_steps"])
    return statistics.mean(against_ref), statistics.mean(against_pursuit), behind


if __name__ == "__main__":
    main()
