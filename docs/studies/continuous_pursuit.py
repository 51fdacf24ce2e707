#!/usr/bin/env python3
"""The continuous study's final scores measured twice: against the reference the
runs were normalised by (an unreachable bound: full speed from the first step,
straight along the shortest chain of zones) and against the pursuit controller
of `lpopl zones reference` (a trajectory the world really produces, so a bound
from the other side: the optimum is at least as good).

Usage: python3 docs/studies/continuous_pursuit.py OUT [LPOPL]

OUT is the study's folder (as for continuous_figure.py), LPOPL the binary
(default target/release/lpopl). A run's final test gives each task's score s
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
    root = os.path.join(out, "zones-sequence")
    refs = {}
    rows = []
    for algo in sorted(os.listdir(root)):
        for lay in sorted(os.listdir(os.path.join(root, algo))):
            m = re.fullmatch(r"map(\d+)", lay)
            if not m:
                continue
            layout = m.group(1)
            if layout not in refs:
                got = subprocess.run(
                    [lpopl, "zones", "reference", "--tasks", "zones-sequence",
                     "--layout", layout, "--json"],
                    check=True, capture_output=True, text=True).stdout
                refs[layout] = json.loads(got)
            ref = refs[layout]
            gamma = ref["gamma"]
            for seed in sorted(os.listdir(os.path.join(root, algo, lay))):
                run = os.path.join(root, algo, lay, seed)
                if not os.path.exists(os.path.join(run, "summary.json")):
                    continue
                with open(os.path.join(run, "curve.csv"), encoding="utf-8") as fh:
                    table = [r for r in csv.reader(fh) if r]
                last = [float(x) for x in table[-1][1:-1]]
                against_ref, against_pursuit, behind = [], [], []
                for s, t in zip(last, ref["tasks"]):
                    r, p = t["value"], t["pursuit_value"]
                    against_ref.append(s)
                    against_pursuit.append(s * r / p if p > 0 else 0.0)
                    if s > 0 and t["pursuit_steps"] is not None:
                        steps = t["steps"] + round(math.log(s) / math.log(gamma))
                        behind.append(steps - t["pursuit_steps"])
                rows.append((algo, layout, seed, statistics.mean(against_ref),
                             statistics.mean(against_pursuit), behind))
    print("| layout | algorithm | runs | final score against the reference: median "
          "| against the pursuit controller: median | lowest | highest "
          "| steps beyond the pursuit's, satisfied tasks: median (range) |")
    print("|---|---|---|---|---|---|---|---|")
    names = {"lpopl": "LPOPL-SAC", "dqn-l": "SAC-L"}
    for layout in sorted(refs) + ["all"]:
        for algo in ("lpopl", "dqn-l"):
            sel = [r for r in rows if r[0] == algo and layout in (r[1], "all")]
            if not sel:
                continue
            pur = [r[4] for r in sel]
            beh = [b for r in sel for b in r[5]]
            spread = (f"{statistics.median(beh):g} ({min(beh)} to {max(beh)})"
                      if beh else "-")
            where = f"layout {layout}" if layout != "all" else "all layouts"
            print(f"| {where} | {names.get(algo, algo)} | {len(sel)} "
                  f"| {statistics.median(r[3] for r in sel):.3f} "
                  f"| {statistics.median(pur):.3f} | {min(pur):.3f} | {max(pur):.3f} "
                  f"| {spread} |")


if __name__ == "__main__":
    main()
