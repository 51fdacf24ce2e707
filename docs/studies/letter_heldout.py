#!/usr/bin/env python3
"""The letter world's held-out sets (and the zones world's, heldout.json): one row
per set, over the `lpopl eval --json` outputs given (one per set and training
seed, named heldout-SET.json).

    python3 docs/studies/letter_heldout.py runs-letter/eval/seed*/heldout-*.json

Per set: its tasks, the seeds, the success and violation rates over all their
episodes, the worst task's success in any seed, the mean steps of the successful
episodes against the exact optimum's over the same episodes, and how many tasks
are within 5 % of it (mean steps over the seeds). Then, for the sets whose
episodes made first choices, the share of first choices that were optimal, over
all episodes and over those on trap layouts (where every nearest first
progression makes the whole task longer).
"""
import json
import os
import sys
from collections import defaultdict


def main(paths):
    sets = defaultdict(list)
    for p in paths:
        name = os.path.basename(p).removesuffix(".json").removeprefix("heldout-")
        sets[name].append(json.load(open(p)))
    print("| set | tasks | seeds | success (worst task) | violation | steps / optimum's | tasks within 5 % |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, runs in sets.items():
        n = len(runs)
        ts = runs[0]["tasks"]
        success = sum(r["success"] for r in runs) / n
        violation = sum(r["violation"] for r in runs) / n
        worst = min(t["success"] for r in runs for t in r["tasks"])
        steps = sum(r["mean_steps"] for r in runs) / n
        opt = sum(r["optimal_mean_steps"] for r in runs) / n
        # A task some seed never satisfied is not within.
        within = sum(
            all(r["tasks"][i]["mean_steps"] is not None for r in runs)
            and sum(r["tasks"][i]["mean_steps"] for r in runs)
            <= 1.05 * sum(r["tasks"][i]["optimal_mean_steps"] for r in runs)
            for i in range(len(ts))
        )
        print(f"| {name} | {len(ts)} | {n} | {success:.4f} ({worst:.2f}) | {violation:.3f} | "
              f"{steps:.2f} / {opt:.2f} ({100 * (steps / opt - 1):+.1f} %) | {within} |")
    print(f"\n{runs[0]['episodes']} episodes per task and seed.\n")
    # One first letter per task, or a world without first choices (zones): no
    # choice to make.
    chosen = {name: runs for name, runs in sets.items()
              if "traps" in runs[0] and sum(r["traps"] for r in runs)}
    if not chosen:
        return
    print("| set | first choices | optimal | trap layouts | optimal on traps |")
    print("| --- | --- | --- | --- | --- |")
    for name, runs in chosen.items():
        c = sum(r["first_choices"] for r in runs)
        o = sum(r["optimal_first_choices"] for r in runs)
        t = sum(r["traps"] for r in runs)
        ot = sum(r["optimal_trap_choices"] for r in runs)
        share = f"{ot / t:.3f}" if t else "—"
        print(f"| {name} | {c} | {o / c:.3f} | {t} | {share} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
