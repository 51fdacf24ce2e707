#!/usr/bin/env python3
"""The letter world's benchmark table: lpopl's evaluations (`lpopl eval --json`
outputs, one per training seed) beside the published numbers of
docs/data/published-letter.csv.

    python3 docs/studies/letter_table.py docs/data/letter-seed0/bench.json [MORE.json ...]

Per task: lpopl's success rate and mean steps of the successful episodes (means
over the given evaluations), the exact optimum's mean steps over the same episodes
and lpopl's excess over it, then each published method's success / steps.
"""
import csv
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PUBLISHED = os.path.join(HERE, "..", "data", "published-letter.csv")
METHODS = ["DeepLTL", "GCRL-LTL", "LTL2Action"]


def published():
    rows = csv.DictReader(line for line in open(PUBLISHED) if not line.startswith("#"))
    table = {}
    for r in rows:
        table.setdefault(r["task"], {}).setdefault(r["method"], {})[r["metric"]] = r["value"]
    return table


def main(paths):
    runs = [json.load(open(p)) for p in paths]
    pub = published()
    head = "| task | lpopl success / steps | optimum's steps | over the optimum |"
    head += "".join(f" {m} |" for m in METHODS)
    print(head)
    print("|" + " --- |" * (4 + len(METHODS)))
    for i, task in enumerate(runs[0]["tasks"]):
        per = [r["tasks"][i] for r in runs]
        success = sum(t["success"] for t in per) / len(per)
        steps = sum(t["mean_steps"] for t in per) / len(per)
        opt = sum(t["optimal_mean_steps"] for t in per) / len(per)
        f = task["formula"]
        # lpopl prints a formula simplified; the published file keeps it as written.
        source = next((k for k in pub if k.replace(" ", "") == f.replace(" ", "")), None)
        others = ""
        for m in METHODS:
            v = pub.get(source, {}).get(m, {})
            others += f" {v['success']} / {v['mean_steps']} |" if v else " — |"
        shown = f.replace("|", "\\|")
        print(f"| `{shown}` | {success:.3f} / {steps:.1f} | {opt:.1f} | "
              f"{100 * (steps / opt - 1):+.1f} % |{others}")
    print(f"\n{len(runs)} training seed(s), {runs[0]['episodes']} episodes per task each.")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
