#!/usr/bin/env python3
"""The letter world's benchmark table: lpopl's evaluations (`lpopl eval --json`
outputs, one per training seed) beside the published numbers of
docs/data/published-letter.csv.

    python3 docs/studies/letter_table.py [--runs RUN ... --] BENCH.json [MORE.json ...]

Per task: lpopl's success rate and mean steps of the successful episodes (means
over the given evaluations, one per training seed), the exact optimum's mean steps
over the same episodes and lpopl's excess over it, the lowest success of any one
seed, then each published method's success / steps. With --runs (the training run
folders), a line on their training steps and wall-clock time (summary.json).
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
    head = "| task | lpopl success / steps | optimum's steps | over the optimum | worst seed |"
    head += "".join(f" {m} |" for m in METHODS)
    print(head)
    print("|" + " --- |" * (5 + len(METHODS)))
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
        worst = min(t["success"] for t in per)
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
    runs = []
    if args[:1] == ["--runs"]:
        end = args.index("--")
        runs, args = args[1:end], args[end + 1:]
    if not args:
        sys.exit(__doc__)
    main(args)
    if runs:
        training(runs)
