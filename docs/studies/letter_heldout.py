#!/usr/bin/env python3
"""The letter world's held-out sets: one row per `lpopl eval --json` output.

    python3 docs/studies/letter_heldout.py docs/data/letter-seed0/heldout-*.json

Per file: its tasks, the success and violation rates over all their episodes, the
worst task's success, the mean steps of the successful episodes against the exact
optimum's over the same episodes, and how many tasks are within 5 % of it.
"""
import json
import os
import sys


def main(paths):
    print("| set | tasks | success (worst task) | violation | steps / optimum's | tasks within 5 % |")
    print("| --- | --- | --- | --- | --- | --- |")
    for p in paths:
        b = json.load(open(p))
        ts = b["tasks"]
        worst = min(t["success"] for t in ts)
        within = sum(t["mean_steps"] <= 1.05 * t["optimal_mean_steps"] for t in ts)
        over = 100 * (b["mean_steps"] / b["optimal_mean_steps"] - 1)
        name = os.path.basename(p).removesuffix(".json").removeprefix("heldout-")
        print(f"| {name} | {len(ts)} | {b['success']:.4f} ({worst:.2f}) | {b['violation']:.3f} | "
              f"{b['mean_steps']:.2f} / {b['optimal_mean_steps']:.2f} ({over:+.1f} %) | {within} |")
    print(f"\n{b['episodes']} episodes per task.")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
