#!/usr/bin/env python3
"""Draws the zero-shot study's figure: success (top row) and mean normalised score
of the satisfied tasks (bottom row; a covered task scores 1, so coverage is not
drawn there) against the number of training tasks, one
column per held-out shape, for exact coverage (--compose off), composition with
exit models and planning (safe) and the relaxed rule, at slip 0. Each point is the
mean over the maps and seeds found under OUT/eval/ (folders named
tabular-mixedK-mapM-seedS); the bars span the lowest and highest of them. The
mixed panel also shows the curve LTL-Transfer reports for its relaxed rule (its
DQN agents on map 0, read from the result figures published with its code; not rerun here;
without slip, so drawn only at slip 0).

Usage: python3 docs/studies/zero_shot_figure.py OUT FIGURE.svg [SLIP]

It also prints the figure's numbers as a table (success, violations and mean
score of the satisfied per training-set size, rule and shape).

No dependencies: the SVG is written directly.
"""
import json
import os
import re
import sys
from collections import defaultdict

SHAPES = ["hard", "soft", "soft-strict", "mixed", "none"]
SERIES = [  # (file prefix, label, colour)
    ("off", "covered (learned exactly)", "#888888"),
    ("relaxed", "relaxed rule (LTL-Transfer's, on lpopl's agents)", "#e08a1e"),
    ("safe", "exit models + planning (lpopl)", "#1f5fbf"),
]
# LTL-Transfer, relaxed rule, trained on K mixed tasks, tested on 100 mixed tasks.
# Drawn where its evaluations exist (the grid-slip target writes them).
TOLERANT = ("safe-tol0.2", "exit models + planning, tolerance 0.2", "#7b3fbf")
PEER = {5: 0.74, 10: 0.80, 15: 0.87, 20: 0.89, 30: 0.92, 40: 0.93, 50: 0.93}

W, H = 190, 150  # one panel
ML, MT, MB, MR = 52, 34, 40, 10


def collect(out, slip, series):
    """{(series, shape, metric): {K: [values over maps and seeds]}}"""
    data = defaultdict(lambda: defaultdict(list))
    root = os.path.join(out, "eval")
    for d in sorted(os.listdir(root)):
        m = re.fullmatch(r"tabular-mixed(\d+)-map(\d+)-seed(\d+)", d)
        if not m:
            continue
        k = int(m.group(1))
        for shape in SHAPES:
            for prefix, _, _ in series:
                name = f"off-{shape}.json" if prefix == "off" else f"{prefix}-slip{slip}-{shape}.json"
                p = os.path.join(root, d, name)
                if not os.path.exists(p):
                    continue
                with open(p, encoding="utf-8") as fh:
                    r = json.load(fh)
                if prefix == "off":
                    n = len(r["tasks"])
                    data[(prefix, shape, "success")][k].append(r["covered"] / n)
                    data[(prefix, shape, "score")][k].append(1.0)
                else:
                    data[(prefix, shape, "success")][k].append(r["success"])
                    data[(prefix, shape, "violation")][k].append(r["violation"])
                    data[(prefix, shape, "score")][k].append(r["mean_score_satisfied"] or 0.0)
    return data


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    out, fig = argv[0], argv[1]
    slip = argv[2] if len(argv) > 2 else "0"
    series_all = SERIES + [TOLERANT]
    data = collect(out, slip, series_all)
    shown = [x for x in series_all if x in SERIES or any(key[0] == x[0] for key in data)]
    if not data:
        print(f"error: no evaluations under {out}/eval", file=sys.stderr)
        return 1
    ks = sorted({k for series in data.values() for k in series} | set(PEER))
    kmin, kmax = min(ks), max(ks)
    pw, ph = W - ML - MR, H - MT - MB
    parts = []

    def x_of(k, col):
        return col * W + ML + (k - kmin) / (kmax - kmin) * pw

    def y_of(v, row):
        return row * H + MT + (1 - v) * ph

    for row, metric in enumerate(["success", "score"]):
        for col, shape in enumerate(SHAPES):
            x0, y0 = col * W + ML, row * H + MT
            parts.append(f'<rect x="{x0}" y="{y0}" width="{pw}" height="{ph}" fill="none" stroke="#000" stroke-width="0.6"/>')
            for v in (0, 0.25, 0.5, 0.75, 1):
                y = y_of(v, row)
                parts.append(f'<line x1="{x0}" x2="{x0 + pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#ddd" stroke-width="0.5"/>')
                if col == 0:
                    parts.append(f'<text x="{x0 - 4}" y="{y + 3:.1f}" text-anchor="end">{v:g}</text>')
            for k in (10, 20, 30, 40, 50):
                parts.append(f'<text x="{x_of(k, col):.1f}" y="{y0 + ph + 12}" text-anchor="middle">{k}</text>')
            if row == 0:
                parts.append(f'<text x="{x0 + pw / 2}" y="{y0 - 8}" text-anchor="middle" font-weight="bold">{shape}</text>')
            else:
                parts.append(f'<text x="{x0 + pw / 2}" y="{y0 + ph + 26}" text-anchor="middle">training tasks (mixed)</text>')
            if col == 0:
                label = "success" if metric == "success" else "score of the satisfied"
                parts.append(f'<text transform="translate({x0 - 34},{y0 + ph / 2}) rotate(-90)" text-anchor="middle">{label}</text>')
            lines = [(p, c, data.get((p, shape, metric), {})) for p, _, c in shown
                     if not (p == "off" and metric == "score")]  # covered tasks score 1
            if metric == "success" and shape == "mixed" and float(slip) == 0:
                lines.append(("peer", "#2a9d4a", {k: [v] for k, v in PEER.items()}))
            for prefix, colour, series in lines:
                pts = []
                for k in sorted(series):
                    vals = series[k]
                    mean = sum(vals) / len(vals)
                    x = x_of(k, col)
                    pts.append(f"{x:.1f},{y_of(mean, row):.1f}")
                    if max(vals) > min(vals):
                        parts.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{y_of(min(vals), row):.1f}" y2="{y_of(max(vals), row):.1f}" stroke="{colour}" stroke-width="1"/>')
                    parts.append(f'<circle cx="{x:.1f}" cy="{y_of(mean, row):.1f}" r="2" fill="{colour}"/>')
                dash = {"peer": ' stroke-dasharray="4,2"', "relaxed": ' stroke-dasharray="1.5,2"'}.get(prefix, "")
                if pts:
                    parts.append(f'<polyline points="{" ".join(pts)}" fill="none" stroke="{colour}" stroke-width="1.4"{dash}/>')
    legend = [(label, colour, ' stroke-dasharray="1.5,2"' if p == "relaxed" else "")
              for p, label, colour in shown]
    if float(slip) == 0:  # the peer's curve is without slip
        legend.append(("LTL-Transfer, relaxed, as its published results give it (DQN, map 0)", "#2a9d4a", ' stroke-dasharray="4,2"'))
    ly = 2 * H + 8
    for i, (label, colour, dash) in enumerate(legend):
        x = ML + (i % 2) * 2.5 * W
        y = ly + (i // 2) * 16
        parts.append(f'<line x1="{x}" x2="{x + 22}" y1="{y}" y2="{y}" stroke="{colour}" stroke-width="2"{dash}/>')
        parts.append(f'<text x="{x + 28}" y="{y + 4}">{label}</text>')
    total_w, total_h = 5 * W, 2 * H + 12 + 16 * ((len(legend) + 1) // 2)
    svg = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{total_w}" height="{total_h}" '
           f'viewBox="0 0 {total_w} {total_h}" font-family="sans-serif" font-size="10">'
           f'<rect width="100%" height="100%" fill="#fff"/>' + "".join(parts) + "</svg>\n")
    with open(fig, "w", encoding="utf-8") as fh:
        fh.write(svg)
    print(f"wrote {fig}")
    # The table: per training-set size, per series, the means over maps and seeds.
    print(f"\nslip {slip}; success / violations (episodes) / mean score of the satisfied; "
          "mean over maps and seeds (their number in brackets)\n")
    print("| training tasks | rule | " + " | ".join(SHAPES) + " |")
    print("|---|---|" + "---|" * len(SHAPES))
    mean = lambda v: sum(v) / len(v)
    for k in sorted({k for series in data.values() for k in series}):
        for p, label, _ in shown:
            if p == "off":
                continue
            cells = []
            for shape in SHAPES:
                suc = data.get((p, shape, "success"), {}).get(k)
                if not suc:
                    cells.append("—")
                    continue
                vio = data[(p, shape, "violation")][k]
                sco = data[(p, shape, "score")][k]
                cells.append(f"{mean(suc):.3f} / {mean(vio):.3f} / {mean(sco):.2f} ({len(suc)})")
            if any(c != "—" for c in cells):
                print(f"| {k} | {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
