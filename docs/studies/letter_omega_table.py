#!/usr/bin/env python3
"""The letter world's tasks that never end: lpopl's evaluations (`lpopl eval
--tasks tasks/letter-omega.ltl --semantics ltl --json`, one per training seed)
beside the accepting visits published in docs/data/published-letter.csv.

    python3 docs/studies/letter_omega_table.py OMEGA.json [MORE.json ...]

Per task: lpopl's mean accepting transitions per episode (means over the given
evaluations), the lowest of any one seed, the best any policy has on the same
layouts and lpopl's share of it, the probability of satisfying the task for ever
(the plan's and the best), then each published method's accepting visits.
"""
import csv
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
METHODS = ["DeepLTL", "GCRL-LTL"]


def published():
    path = os.path.join(HERE, "..", "data", "published-letter.csv")
    with open(path) as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        return {
            (r["task"], r["method"]): float(r["value"])
            for r in rows
            if r["metric"] == "accepting_visits"
        }


def main(paths):
    if not paths:
        sys.exit(__doc__)
    evals = [json.load(open(p)) for p in paths]
    pub = published()
    horizon, episodes = evals[0]["horizon"], evals[0]["episodes"]
    print(f"{len(evals)} seeds x {episodes} episodes of {horizon} steps")
    print()
    head = ["task", "accepting visits", "lowest seed", "best", "share of best",
            "probability (best)"] + [f"{m} visits" for m in METHODS]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for i, t in enumerate(evals[0]["tasks"]):
        rows = [e["tasks"][i] for e in evals]
        mean = lambda k: sum(r[k] for r in rows) / len(rows)
        visits, best = mean("accepting_visits"), mean("optimal_accepting_visits")
        low = min(r["accepting_visits"] for r in rows)
        cells = [f"`{t['formula']}`", f"{visits:.2f}", f"{low:.2f}", f"{best:.2f}",
                 f"{visits / best:.3f}" if best else "—",
                 f"{mean('probability'):.3f} ({mean('optimal_probability'):.3f})"]
        cells += [f"{pub[(t['formula'], m)]:g}" if (t["formula"], m) in pub else "—"
                  for m in METHODS]
        print("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
