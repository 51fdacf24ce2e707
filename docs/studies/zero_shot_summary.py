#!/usr/bin/env python3
"""Summarises docs/studies/zero-shot.sh's evaluations: per agent folder under
OUT/eval/ (or the folders given), per shape, the exact coverage (--compose off)
and success / violation / no-plan / mean normalised score of the satisfied, for
the safe and the relaxed rule at each slip, with the seconds to build exit models
and plan; then every evaluation (the safe rule's other tolerances included, files
safe-tolP-slipS-SHAPE.json) as one row with the mean score over all tasks too.
Seeds of one setting are shown as their mean and range.

Usage: python3 docs/studies/zero_shot_summary.py OUT [SETTING-PREFIX]
"""
import json
import os
import re
import sys
from collections import defaultdict

SHAPES = ["hard", "soft", "soft-strict", "mixed", "none"]


def load(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def fmt(vals, digits=2):
    if not vals:
        return "—"
    m = sum(vals) / len(vals)
    if len(vals) == 1 or max(vals) == min(vals):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ({min(vals):.{digits}f}–{max(vals):.{digits}f})"


def main(argv):
    out = argv[0] if argv else "runs-zeroshot"
    prefix = argv[1] if len(argv) > 1 else ""
    root = os.path.join(out, "eval")
    groups = defaultdict(list)  # setting -> [folder]
    for d in sorted(os.listdir(root)):
        if d.startswith(prefix) and os.path.isdir(os.path.join(root, d)):
            groups[re.sub(r"-seed\d+$", "", d)].append(os.path.join(root, d))
    for setting, dirs in groups.items():
        print(f"## {setting} ({len(dirs)} seed(s))\n")
        files = set()
        for d in dirs:
            files |= set(os.listdir(d))
        keys = sorted({m.group(1, 2) for f in files
                       if (m := re.match(r"(safe|relaxed)-slip([\d.]+)-", f))},
                      key=lambda k: (float(k[1]), k[0]))
        print("| shape | covered (off) | " + " | ".join(
            f"{r} slip {s}: success / violation / no plan / score" for r, s in keys) + " |")
        print("|---" * (2 + len(keys)) + "|")
        secs = defaultdict(list)
        for shape in SHAPES:
            row = [shape]
            cov = [load(p)["covered"] / len(load(p)["tasks"]) for d in dirs
                   if os.path.exists(p := os.path.join(d, f"off-{shape}.json"))]
            row.append(fmt(cov))
            for r, s in keys:
                rs = [load(p) for d in dirs
                      if os.path.exists(p := os.path.join(d, f"{r}-slip{s}-{shape}.json"))]
                if not rs:
                    row.append("—")
                    continue
                row.append(" / ".join([
                    fmt([x["success"] for x in rs]),
                    fmt([x["violation"] for x in rs]),
                    fmt([x["no_plan"] / len(x["tasks"]) for x in rs]),
                    fmt([x["mean_score_satisfied"] or 0 for x in rs], 3),
                ]))
                for x in rs:
                    secs[(r, s)].append(x["exit_seconds"] + x["plan_seconds"])
            print("| " + " | ".join(row) + " |")
        print()
        for (r, s), v in secs.items():
            print(f"- {r}, slip {s}: exit models + planning per 100 tasks: "
                  f"{fmt(v)} s (wall clock)")
        print()
        every = sorted({m.group(1, 2, 3) for f in files
                        if (m := re.match(r"(safe|relaxed)(?:-tol([\d.]+))?-slip([\d.]+)-", f))},
                       key=lambda k: (float(k[2]), k[0] != "safe", float(k[1] or 0)))
        print("| rule | tolerance | slip | shape | success | violations | no plan "
              "| mean score | mean score of the satisfied | exit models + planning (s) |")
        print("|---" * 10 + "|")
        for r, tol, s in every:
            name = f"{r}-tol{tol}-slip{s}" if tol else f"{r}-slip{s}"
            for shape in SHAPES:
                rs = [load(p) for d in dirs
                      if os.path.exists(p := os.path.join(d, f"{name}-{shape}.json"))]
                if not rs:
                    continue
                tcol = "—" if r == "relaxed" else (tol or "0")
                print(f"| {r} | {tcol} | {s} | {shape} | "
                      + " | ".join([
                          fmt([x["success"] for x in rs], 3),
                          fmt([x["violation"] for x in rs], 3),
                          fmt([x["no_plan"] for x in rs], 0),
                          fmt([x["mean_score"] for x in rs], 3),
                          fmt([x["mean_score_satisfied"] or 0 for x in rs], 3),
                          fmt([x["exit_seconds"] + x["plan_seconds"] for x in rs], 1),
                      ]) + " |")
        print()

if __name__ == "__main__":
    main(sys.argv[1:])
