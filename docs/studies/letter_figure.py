#!/usr/bin/env python3
"""A benchmark's figure: the benchmark tasks' mean success and mean steps over the
exact optimum against the training steps.

    python3 docs/studies/letter_figure.py [--world zones] OUT FIGURE.svg

OUT as docs/studies/letter.sh writes it: the line is seed 0 at the steps of
OUT/eval/curve/benchN.json (the agent of seed 0's run after N steps) and at its
full run (OUT/eval/seed0/bench.json); the dots are every seed's full run
(OUT/eval/seedS/bench.json), on a log scale of steps. The dashed line is DeepLTL's mean over the same
tasks (docs/data/published-WORLD.csv), after 15 M steps, off the scale. No
dependencies: the SVG is written directly.
"""
import glob
import json
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from letter_table import published  # noqa: E402

W, H = 260, 180  # one panel
ML, MT, MB, MR = 50, 30, 38, 12
BLUE, GREY = "#1f5fbf", "#888"


def point(path):
    """(mean success, mean steps over the optimum in %) of one evaluation."""
    b = json.load(open(path))
    ts = b["tasks"]
    over = [100 * (t["mean_steps"] / t["optimal_mean_steps"] - 1) for t in ts]
    return sum(t["success"] for t in ts) / len(ts), sum(over) / len(over)


def steps_of(run):
    return json.load(open(os.path.join(run, "summary.json")))["steps"]


def panel(x0, title, ylo, yhi, ticks, line, dots, ref, xs):
    """One panel at x0; the training steps on a log scale over xs's range."""
    pw, ph = W - ML - MR, H - MT - MB
    lo, hi = math.log(min(xs)), math.log(max(xs))
    sx = lambda s: x0 + ML + pw * (math.log(s) - lo) / (hi - lo)  # noqa: E731
    sy = lambda v: MT + ph * (1 - (v - ylo) / (yhi - ylo))  # noqa: E731
    p = [f'<text x="{x0 + ML + pw / 2}" y="18" text-anchor="middle" font-size="12">{title}</text>',
         f'<rect x="{x0 + ML}" y="{MT}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>']
    for v in ticks:
        p.append(f'<line x1="{x0 + ML}" x2="{x0 + ML + pw}" y1="{sy(v)}" y2="{sy(v)}" stroke="#eee"/>')
        p.append(f'<text x="{x0 + ML - 4}" y="{sy(v) + 4}" text-anchor="end" font-size="10">{v:g}</text>')
    for s in xs:
        p.append(f'<text x="{sx(s)}" y="{MT + ph + 14}" text-anchor="middle" font-size="9">{s / 1000:g}k</text>')
    p.append(f'<text x="{x0 + ML + pw / 2}" y="{H - 6}" text-anchor="middle" font-size="10">training steps (log scale)</text>')
    if ref is not None and ylo <= ref <= yhi:
        p.append(f'<line x1="{x0 + ML}" x2="{x0 + ML + pw}" y1="{sy(ref)}" y2="{sy(ref)}" stroke="{GREY}" stroke-dasharray="4,3"/>')
        p.append(f'<text x="{x0 + ML + 4}" y="{sy(ref) + 11}" font-size="9" fill="{GREY}">DeepLTL, 15 M steps</text>')
    clip = lambda v: min(max(v, ylo), yhi)  # noqa: E731
    pts = " ".join(f"{sx(s):.1f},{sy(clip(v)):.1f}" for s, v in line)
    p.append(f'<polyline points="{pts}" fill="none" stroke="{BLUE}" stroke-width="1.5"/>')
    for s, v in line:
        p.append(f'<circle cx="{sx(s):.1f}" cy="{sy(clip(v)):.1f}" r="2" fill="{BLUE}"/>')
    for s, v in dots:
        p.append(f'<circle cx="{sx(s):.1f}" cy="{sy(clip(v)):.1f}" r="3" fill="none" stroke="{BLUE}"/>')
    return p


# Per world: the tasks' count in words, and the scale of the steps over the optimum.
WORLDS = {"letter": ("five", 25), "zones": ("six", 100)}


def main(out, figure, world="letter"):
    curve = []
    for f in glob.glob(os.path.join(out, "eval", "curve", "bench*.json")):
        n = int(re.search(r"bench(\d+)\.json$", f).group(1))
        curve.append((n, point(f)))
    seeds = []
    for f in sorted(glob.glob(os.path.join(out, "eval", "seed*", "bench.json"))):
        s = os.path.basename(os.path.dirname(f))
        seeds.append((s, steps_of(os.path.join(out, "runs", s)), point(f)))
    curve += [(n, p) for s, n, p in seeds if s == "seed0"]
    curve.sort()
    xs = sorted({n for n, _ in curve})
    xs = [x for i, x in enumerate(xs) if i in (0, len(xs) - 1) or x in (20000, 100000)]
    count, top = WORLDS[world]
    pub = published(world)
    ref = [float(m["DeepLTL"]["success"]) for m in pub.values() if "success" in m.get("DeepLTL", {})]
    ref_over = None  # the published methods report no optimum
    svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{2 * W}" height="{H}" font-family="sans-serif">',
           f'<rect width="{2 * W}" height="{H}" fill="white"/>']
    svg += panel(0, f"success (mean of the {count} tasks)", 0.7, 1.0, (0.7, 0.8, 0.9, 1.0),
                 [(n, p[0]) for n, p in curve], [(n, p[0]) for _, n, p in seeds],
                 sum(ref) / len(ref), xs)
    svg += panel(W, "mean steps over the optimum (%)", 0, top, tuple(range(0, top + 1, top // 5)),
                 [(n, p[1]) for n, p in curve], [(n, p[1]) for _, n, p in seeds], ref_over, xs)
    svg.append("</svg>")
    open(figure, "w").write("\n".join(svg) + "\n")
    for n, (succ, over) in curve:
        print(f"seed 0 after {n:>7,} steps: success {succ:.3f}, {over:+.1f} % over the optimum")


if __name__ == "__main__":
    args = sys.argv[1:]
    world = "letter"
    if args[:1] == ["--world"] and len(args) > 1:
        world, args = args[1], args[2:]
    if len(args) != 2 or world not in WORLDS:
        sys.exit(__doc__)
    main(*args, world=world)
