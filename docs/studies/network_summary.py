#!/usr/bin/env python3
"""The tables of docs/network.md from the network study's runs
(docs/studies/network.sh), beyond what `lpopl report` prints: each run paired with
the paper network's run of the same task set, algorithm, map and seed.

    python3 docs/studies/network_summary.py runs-network [safety|ablation|convergence|baselines]

Only finished runs (those with a summary.json) count. Per run: "final" is its last
test, "last 20k" the mean of its tests over the last 20 000 steps (as in `lpopl
report`), "at 50k" its test at step 50 000, "best" its best test, "to 0.9" the
first test step whose mean score is 0.9 or more. Cells are medians over the runs.
"""

import csv
import math
import statistics
import sys
from pathlib import Path

WINDOW = 20_000
GROUPS = (("random (0–4)", range(0, 5)), ("adversarial (5–9)", range(5, 10)))
SEEDS = range(3)


def load(run):
    """The run's test points [(step, mean)], or None if it is not finished."""
    if not (run / "summary.json").exists():
        return None
    with open(run / "curve.csv") as f:
        rows = list(csv.reader(f))[1:]
    return [(int(r[0]), float(r[-1])) for r in rows]


def stats(curve):
    last = curve[-1][0]
    window = [m for s, m in curve if s > last - WINDOW] or [curve[-1][1]]
    at50 = [m for s, m in curve if s == 50_000]
    reach = next((s for s, m in curve if m >= 0.9 - 1e-9), None)
    return {
        "final": curve[-1][1],
        "last": statistics.mean(window),
        "at50": at50[0] if at50 else float("nan"),
        "best": max(m for _, m in curve),
        "reach": reach,
    }


def runs(root, tasks, algo, maps):
    """{(map, seed): stats} of the finished runs under root."""
    out = {}
    for m in maps:
        for s in SEEDS:
            c = load(root / tasks / algo / f"map{m}" / f"seed{s}")
            if c:
                out[(m, s)] = stats(c)
    return out


def med(xs):
    xs = list(xs)
    return statistics.median(xs) if xs else float("nan")


def quart(xs):
    xs = sorted(xs)
    if len(xs) < 2:
        return f"{xs[0]:.3f}" if xs else "—"
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return f"{q[0]:.3f}–{q[2]:.3f}"


def steps(xs):
    """Median of the steps to 0.9, a run that never reaches it counting as never;
    "—" when more than half never do (as `lpopl report`)."""
    xs = sorted(float("inf") if x is None else x for x in xs)
    if not xs:
        return "—"
    m = statistics.median(xs)
    return "—" if m == float("inf") else f"{m:,.0f}"


def table(head, rows, text=2):
    """A markdown table, its first `text` columns left-aligned, the others right."""
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" if i < text else "---:" for i in range(len(head))) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()


def safety(root):
    head = ["maps", "network", "runs", "final", "P25–P75", "last 20k", "at 50k", "best test",
            "runs with a test ≥ 0.9", "ahead in last 20k"]
    rows = []
    for group, maps in GROUPS:
        paper = runs(root / "paper", "safety", "lpopl", maps)
        pc = runs(root / "public-code", "safety", "lpopl", maps)
        for name, rs in (("paper (the grid)", paper), ("public code", pc)):
            v = list(rs.values())
            ahead = ""
            if rs is pc:
                pairs = [(paper[k], r) for k, r in pc.items() if k in paper]
                ahead = f"{sum(b['last'] > a['last'] for a, b in pairs)} of {len(pairs)}"
            rows.append([group, name, str(len(v)), f"{med(r['final'] for r in v):.3f}",
                         quart([r["final"] for r in v]), f"{med(r['last'] for r in v):.3f}",
                         f"{med(r['at50'] for r in v):.3f}", f"{med(r['best'] for r in v):.3f}",
                         f"{sum(r['best'] >= 0.9 for r in v)} of {len(v)}", ahead])
    table(head, rows)


def ablation(root):
    settings = [("paper (the grid)", "paper"), ("depth only: 3 × 64", "depth"),
                ("raw features only", "raw"), ("initialisation only", "init"),
                ("loss 0.5·Σ only", "loss"), ("public code (all four)", "public-code")]
    head = ["setting"]
    for m in (0, 5):
        head += [f"map {m}: last 20k (seeds 0 / 1 / 2)", "median", "at 50k", "final"]
    rows = []
    for name, sub in settings:
        cells = [name]
        for m in (0, 5):
            rs = runs(root / sub, "safety", "lpopl", [m])
            if not rs:
                cells += ["not yet run", "", "", ""]
                continue
            v = [rs[k] for k in sorted(rs)]
            per = " / ".join(f"{r['last']:.3f}" for r in v)
            if len(v) < len(SEEDS):
                per += f" ({len(v)} of {len(SEEDS)})"
            cells += [per, f"{med(r['last'] for r in v):.3f}", f"{med(r['at50'] for r in v):.3f}",
                      f"{med(r['final'] for r in v):.3f}"]
        rows.append(cells)
    table(head, rows)


def reached(pairs):
    """The steps to 0.9 of each pair of runs (paper, public code) that both reach it."""
    return [(a["reach"], b["reach"]) for a, b in pairs
            if a["reach"] is not None and b["reach"] is not None]


def convergence(root):
    head = ["tasks", "maps", "network", "runs", "final", "last 20k", "steps to 0.9",
            "per run: steps to 0.9, public code − paper (median, range)",
            "public code first to 0.9"]
    rows = []
    pooled = []
    for tasks in ("sequence", "interleaving"):
        for group, maps in GROUPS:
            pc = runs(root / "public-code", tasks, "lpopl", maps)
            paper = {k: r for k, r in runs(root / "paper", tasks, "lpopl", maps).items() if k in pc}
            if not pc:
                continue
            pairs = [(paper[k], pc[k]) for k in pc if k in paper]
            pooled += pairs
            both = reached(pairs)
            diffs = sorted(b - a for a, b in both)
            diff = (f"{med(diffs):+,.0f} ({diffs[0]:+,} to {diffs[-1]:+,})" if diffs else "—")
            first = sum((b["reach"] or float("inf")) < (a["reach"] or float("inf")) for a, b in pairs)
            for name, rs in (("paper (the grid)", paper), ("public code", pc)):
                v = list(rs.values())
                mine = rs is pc
                rows.append([tasks, group, name, str(len(v)), f"{med(r['final'] for r in v):.3f}",
                             f"{med(r['last'] for r in v):.3f}", steps(r["reach"] for r in v),
                             diff if mine else "", f"{first} of {len(pairs)}" if mine else ""])
    print("(The paper network's runs: the same maps and seeds as the public code's.)\n")
    table(head, rows, text=3)
    both = reached(pooled)
    if both:
        first = sum(b < a for a, b in both)
        n = sum(b != a for a, b in both)
        k = min(first, n - first)
        p = min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)
        diff = statistics.median(b - a for a, b in both)
        print(f"All {len(both)} pairs that both reach 0.9: the public code's network first in "
              f"{first}, by a median of {diff:+,.0f} steps (public code − paper); two-sided "
              f"sign test over the {n} untied pairs: p = {p:.2g}.\n")


def baselines(root):
    head = ["algorithm", "maps", "runs (paired)", "final: paper → public code",
            "last 20k: paper → public code", "public code ahead / behind in last 20k"]
    rows = []
    for algo in ("lpopl", "dqn-l", "hrl-e", "hrl-l"):
        for group, maps in GROUPS:
            pc = runs(root / "public-code", "safety", algo, maps)
            paper = runs(root / "paper", "safety", algo, maps)
            pairs = [(paper[k], pc[k]) for k in pc if k in paper]
            if not pairs:
                continue
            a = [p for p, _ in pairs]
            b = [q for _, q in pairs]
            rows.append([algo, group, str(len(pairs)),
                         f"{med(r['final'] for r in a):.3f} → {med(r['final'] for r in b):.3f}",
                         f"{med(r['last'] for r in a):.3f} → {med(r['last'] for r in b):.3f}",
                         f"{sum(q['last'] > p['last'] for p, q in pairs)} / "
                         f"{sum(q['last'] < p['last'] for p, q in pairs)}"])
    table(head, rows)


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    root = Path(sys.argv[1])
    if not (root / "paper").is_dir():
        sys.exit(f"error: {root / 'paper'} is missing: run docs/studies/network.sh {root} first")
    which = sys.argv[2:] or ["safety", "ablation", "convergence", "baselines"]
    for w in which:
        f = {"safety": safety, "ablation": ablation, "convergence": convergence,
             "baselines": baselines}.get(w)
        if f is None:
            sys.exit(f"error: unknown table `{w}` (safety, ablation, convergence, baselines)")
        print(f"## {w}\n")
        f(root)


if __name__ == "__main__":
    main()
