#!/usr/bin/env python3
"""Draws the continuous study's figure and prints its table: the mean normalised
test score of one zones task set (the sequence tasks unless --tasks names
another) against the training steps, one panel per
layout and one for all of them, LPOPL-SAC against SAC-L. Each curve is the median
over the seeds (over layouts and seeds in the last panel); the band spans the
lowest and highest of them. A run's score at a test is the mean over its tasks of
its curve.csv's scores, each measured against the task's optimum (as
continuous_scores.py does, whichever value the run was scored against).

Usage: python3 docs/studies/continuous_figure.py OUT FIGURE.svg [LPOPL] [--tasks SET]

The table (markdown, on stdout) gives per layout and overall the median, lowest
and highest final score, the number of runs and the median share of the tasks
satisfied at all (a score above 0) at the last test. No dependencies: the SVG is
written directly.
"""
import argparse
import os
import statistics
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from continuous_scores import references, rescaled, runs  # noqa: E402

SERIES = [  # (folder, label, colour)
    ("lpopl", "LPOPL-SAC", "#1f5fbf"),
    ("dqn-l", "SAC-L", "#e08a1e"),
]
W, H = 210, 160  # one panel
ML, MT, MB, MR = 46, 30, 38, 12


def curve(run, ref):
    """[(step, mean score, share of the tasks satisfied)] of a finished run,
    against the optimum."""
    return [(step, statistics.mean(tasks), sum(x > 0 for x in tasks) / len(tasks))
            for step, tasks in rescaled(run, ref)]


def collect(out, lpopl, tasks):
    """{(series, layout): [curve of each seed]}, finished runs only (folders
    OUT/TASKS/ALGO/mapM/seedS, as `lpopl report` reads them)."""
    data = defaultdict(list)
    names = {series for series, _, _ in SERIES}
    for got, series, layout, run in runs(out):
        if got == tasks and series in names and os.path.exists(os.path.join(run, "summary.json")):
            data[(series, layout)].append(curve(run, references(lpopl, tasks, layout)))
    return data


def band(curves):
    """[(step, median, low, high)] over the curves, at the steps they share."""
    n = min(len(c) for c in curves)
    out = []
    for j in range(n):
        v = [c[j][1] for c in curves]
        out.append((curves[0][j][0], statistics.median(v), min(v), max(v)))
    return out


def panel(x0, y0, title, groups, xmax):
    """SVG of one panel at (x0, y0): groups = [(colour, band)]."""
    pw, ph = W - ML - MR, H - MT - MB
    sx = lambda s: x0 + ML + pw * s / xmax  # noqa: E731
    sy = lambda v: y0 + MT + ph * (1 - v)  # noqa: E731
    p = [f'<text x="{x0 + ML + pw / 2}" y="{y0 + 18}" text-anchor="middle" font-size="12">{title}</text>']
    p.append(f'<rect x="{x0 + ML}" y="{y0 + MT}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>')
    for v in (0, 0.5, 0.9, 1):
        dash = ' stroke-dasharray="3,3"' if v == 0.9 else ""
        p.append(f'<line x1="{x0 + ML}" x2="{x0 + ML + pw}" y1="{sy(v)}" y2="{sy(v)}" stroke="#ddd"{dash}/>')
        p.append(f'<text x="{x0 + ML - 4}" y="{sy(v) + 4}" text-anchor="end" font-size="10">{v:g}</text>')
    for s in (0, xmax / 2, xmax):
        p.append(f'<text x="{sx(s)}" y="{y0 + MT + ph + 14}" text-anchor="middle" font-size="10">{s / 1000:g}k</text>')
    p.append(f'<text x="{x0 + ML + pw / 2}" y="{y0 + H - 6}" text-anchor="middle" font-size="10">training steps</text>')
    for colour, b in groups:
        if not b:
            continue
        hi = " ".join(f"{sx(s):.1f},{sy(h):.1f}" for s, _, _, h in b)
        lo = " ".join(f"{sx(s):.1f},{sy(lw):.1f}" for s, _, lw, _ in reversed(b))
        p.append(f'<polygon points="{hi} {lo}" fill="{colour}" fill-opacity="0.15" stroke="none"/>')
        med = " ".join(f"{sx(s):.1f},{sy(m):.1f}" for s, m, _, _ in b)
        p.append(f'<polyline points="{med}" fill="none" stroke="{colour}" stroke-width="1.6"/>')
    return p


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="the study's folder")
    ap.add_argument("figure", help="the SVG to write")
    ap.add_argument("lpopl", nargs="?", default="target/release/lpopl", help="the lpopl binary")
    ap.add_argument("--tasks", default="zones-sequence", help="the task set (a folder of OUT)")
    args = ap.parse_args()
    out, fig = args.out, args.figure
    data = collect(out, args.lpopl, args.tasks)
    layouts = sorted({lay for _, lay in data})
    if not layouts:
        sys.exit(f"no finished runs under {out}/{args.tasks}")
    xmax = max(c[-1][0] for cs in data.values() for c in cs)
    panels = [(f"layout {lay}", {s: data.get((s, lay), []) for s, _, _ in SERIES}) for lay in layouts]
    panels.append(("all layouts", {s: [c for lay in layouts for c in data.get((s, lay), [])] for s, _, _ in SERIES}))
    width, height = W * len(panels), H + 26
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif">',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    for i, (title, by) in enumerate(panels):
        groups = [(colour, band(by[s]) if by[s] else []) for s, _, colour in SERIES]
        svg += panel(i * W, 0, title, groups, xmax)
    x = ML
    for _, label, colour in SERIES:
        svg.append(f'<line x1="{x}" x2="{x + 18}" y1="{H + 12}" y2="{H + 12}" stroke="{colour}" stroke-width="2"/>')
        svg.append(f'<text x="{x + 22}" y="{H + 16}" font-size="11">{label}</text>')
        x += 120
    svg.append(f'<text x="{x}" y="{H + 16}" font-size="11">median over seeds, band: lowest to highest; dashed: 0.9</text>')
    svg.append("</svg>")
    with open(fig, "w", encoding="utf-8") as fh:
        fh.write("\n".join(svg) + "\n")
    print("| layout | algorithm | runs | steps | final score against the optimum: median | lowest | highest | tasks satisfied (median) |")
    print("|---|---|---|---|---|---|---|---|")
    for title, by in panels:
        for s, label, _ in SERIES:
            finals = [c[-1][1] for c in by[s]]
            if not finals:
                continue
            steps = by[s][0][-1][0]
            solved = statistics.median(c[-1][2] for c in by[s])
            print(f"| {title} | {label} | {len(finals)} | {steps} | {statistics.median(finals):.3f} "
                  f"| {min(finals):.3f} | {max(finals):.3f} | {solved:.0%} |")


if __name__ == "__main__":
    main()
