#!/usr/bin/env python3
"""Summarises the new-tasks study (docs/studies/new-tasks.sh): zero-shot coverage
and scores, and warm against cold starts (the first test step whose mean reaches
0.9 and 1.0), per learner.

    python3 docs/studies/new_tasks_summary.py runs-newtasks
"""

import csv
import json
import statistics
import sys
from pathlib import Path


def first_reaching(curve, threshold):
    with open(curve) as f:
        rows = list(csv.reader(f))
    for row in rows[1:]:
        if float(row[-1]) >= threshold - 1e-9:
            return int(row[0])
    return None


def fmt(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    q = statistics.quantiles(xs, n=4, method="inclusive") if len(xs) > 1 else [xs[0]] * 3
    return f"{statistics.median(xs):,.0f} ({q[0]:,.0f}–{q[2]:,.0f})"


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs-newtasks")
    for learner in ["tabular", "dqn"]:
        zs = sorted((root / learner / "zero-shot").glob("*.json"))
        if not zs:
            continue
        print(f"## {learner}\n")
        print("| run | covered | mean score of covered | covered tasks |")
        print("|---|---|---|---|")
        for p in zs:
            z = json.loads(p.read_text())
            names = [t["formula"] for t in z["tasks"] if t["covered"]]
            scores = " ".join(f"{t['score']:.3f}" for t in z["tasks"] if t["covered"])
            ms = "—" if z["mean_score"] is None else f"{z['mean_score']:.3f}"
            print(f"| {p.stem} | {z['covered']}/{len(z['tasks'])} | {ms} | {scores} |")
        print()
        for group, maps in [("random maps 0–4", range(0, 5)), ("adversarial maps 5–9", range(5, 10))]:
            rows = {}
            for kind in ["warm", "cold"]:
                base = root / f"{learner}-{kind}" / "interleaving" / "lpopl"
                for m in maps:
                    for s in range(3):
                        c = base / f"map{m}" / f"seed{s}" / "curve.csv"
                        if (c.parent / "summary.json").exists():  # finished runs only
                            rows.setdefault(kind, []).append(
                                (first_reaching(c, 0.9), first_reaching(c, 1.0), f"map{m}-seed{s}")
                            )
            if not rows:
                continue
            steps_table(f"{group}: steps to 0.9 and to 1.0, median (25th–75th percentile)", rows)
            if "warm" in rows and "cold" in rows:
                cold = {r[2]: r for r in rows["cold"]}
                ratios = [
                    c[0] / w[0]
                    for w in rows["warm"]
                    for c in [cold.get(w[2])]
                    if c and w[0] and c[0]
                ]
                if ratios:
                    print(f"per run, cold / warm steps to 0.9: median {statistics.median(ratios):.1f}×, "
                          f"range {min(ratios):.1f}–{max(ratios):.1f}×\n")
    large(root)


def steps_table(title, rows):
    """Prints steps to 0.9 and to 1.0 per start kind; `rows[kind]` holds
    (steps to 0.9, steps to 1.0, ...) per run."""
    print(f"{title}\n")
    print("| start | runs | to 0.9 | to 1.0 | never 1.0 |")
    print("|---|---|---|---|---|")
    for kind, rs in rows.items():
        never = sum(1 for r in rs if r[1] is None)
        print(f"| {kind} | {len(rs)} | {fmt([r[0] for r in rs])} | {fmt([r[1] for r in rs])} | {never} |")
    print()


def large(root):
    zs = sorted((root / "large").glob("zero-shot-*.json"))
    if not zs:
        return
    print("## large: 40 training tasks, 10 held out\n")
    per = {}
    for p in zs:
        for t in json.loads(p.read_text())["tasks"]:
            per.setdefault(t["formula"], []).append(t)
    print("| held-out task | covered (runs) | zero-shot scores | missing sub-tasks |")
    print("|---|---|---|---|")
    for f, ts in per.items():
        sc = [t["score"] for t in ts if t["score"] is not None]
        scores = f"{min(sc):.3f}–{max(sc):.3f}" if sc else "not run"
        miss = " ; ".join(f"`{m}`" for m in ts[0]["missing"]) or "none"
        print(f"| `{f}` | {sum(t['covered'] for t in ts)}/{len(ts)} | {scores} | {miss} |")
    print()
    rows = {}
    for kind in ["warm", "cold"]:
        for c in sorted((root / "large" / f"heldout-{kind}").glob("lpopl/map*/seed*/summary.json")):
            c = c.parent / "curve.csv"
            rows.setdefault(kind, []).append((first_reaching(c, 0.9), first_reaching(c, 1.0)))
    if rows:
        steps_table("held-out tasks learned, maps 0–9 × 3 seeds: steps to 0.9 and to 1.0, "
                    "median (25th–75th)", rows)


if __name__ == "__main__":
    main()
