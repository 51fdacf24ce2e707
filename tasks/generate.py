#!/usr/bin/env python3
"""Writes a set of random co-safe LTL tasks over the craft world's propositions.

The tasks are in the style of the transfer literature on LTL tasks (LTL2Action,
Vaezipoor et al. 2021; Leon et al.'s systematic generalisation; the paper's own
sequence and interleaving sets): over the eight object propositions `a`..`h`
(got_wood, used_toolshed, used_workbench, got_grass, used_factory, got_iron,
used_bridge, used_axe) each task is one of

- a sequence   F(x1 & F(x2 & ... F xn)), n = 3..5 distinct objects;
- an interleaving of a sequence of 2..4 objects and one of 3..4, joined by &;
- an avoidance sequence of 3..4 objects: each step `!p U (x & ...)`, reaching
  the next object while keeping away from one other object p (never one of the
  sequence);
- a sequence of 3..4 objects with a next step: some `F(x & F y)` becomes
  `F(x & X F y)` (or, half of the time, an avoidance sequence's
  `!p U (x & X(!p U y))`), so that y must come strictly after x.

The families take turns: task i is of family i mod 4, in the order above.
Duplicate formulas are drawn again.

The same arguments give the same file (Python's `random.Random(seed)`; stdlib
only). Formulas are written with the long proposition names, one per line, with a
comment naming the family and the object letters, and a header that records the
command. Check the sub-task count with `lpopl ltl subtasks FILE`.

With `--held-out K`, every K-th task (tasks K-1, 2K-1, ...) is held out: the
command writes `OUT-train.ltl` and `OUT-heldout.ltl` (OUT from `--out`, which is
then required). With K prime to 4 every family has tasks held out; the new-tasks
study (docs/new-tasks.md) trains on 40 of the 50 tasks of `--n 50 --seed 0` (the
set in tasks/transfer50.ltl) and holds out 10 with `--held-out 5`.

With `--zero-shot DIR` it writes instead the zero-shot benchmark (docs/zero-shot.md):
conjunctions of `F p` over 2-5 of the nine propositions (the objects and
at_shelter) with 1-2 orderings between disjoint pairs, in five shapes -- hard
`(!x U y) & F x`, soft `F (y & F x)`, soft-strict `F (y & X F x)`, mixed (one of
the three per pair) and none (no ordering). It writes training sets
`train-mixed-K.ltl`, K = 10, 20, 30, 40, 50 (nested: the first K of one draw of
50 mixed tasks), and held-out sets `heldout-SHAPE.ltl` of 100 tasks each, drawn
after the training tasks; no formula appears twice in the family (conjuncts are
sorted, so a reordering counts as the same formula), so the held-out sets are
disjoint from every training set.

Usage: python3 tasks/generate.py [--n 50] [--seed 0] [--held-out K] [--out FILE]
       python3 tasks/generate.py --zero-shot DIR [--seed 0]
"""

import argparse
import random
import sys

OBJECTS = [
    ("a", "got_wood"),
    ("b", "used_toolshed"),
    ("c", "used_workbench"),
    ("d", "got_grass"),
    ("e", "used_factory"),
    ("f", "got_iron"),
    ("g", "used_bridge"),
    ("h", "used_axe"),
]
NAME = dict(OBJECTS)
LETTERS = [k for k, _ in OBJECTS]
FAMILIES = ["sequence", "interleaving", "avoidance", "next"]


def pick(rng, n, exclude=()):
    """n distinct object letters, none of `exclude`."""
    pool = [x for x in LETTERS if x not in exclude]
    return rng.sample(pool, n)


def sequence(xs, avoid=None, nexts=()):
    """F(x1 & F(x2 & ...)); with `avoid`, every F is `!p U`; a step i in `nexts`
    puts X in front of the eventuality that follows x_i."""
    def ev(i, body):
        if avoid is not None:
            return f"!{NAME[avoid]} U ({body})" if "&" in body else f"!{NAME[avoid]} U {body}"
        return f"F ({body})" if "&" in body else f"F {body}"

    inner = NAME[xs[-1]]
    out = ev(len(xs) - 1, inner)
    for i in range(len(xs) - 2, -1, -1):
        rest = out
        if i in nexts:
            rest = f"X ({rest})"
        out = ev(i, f"{NAME[xs[i]]} & {rest}")
    return out


def task(rng, family):
    if family == "sequence":
        xs = pick(rng, rng.randint(3, 5))
        return sequence(xs), "".join(xs)
    if family == "interleaving":
        xs = pick(rng, rng.randint(2, 4))
        ys = pick(rng, rng.randint(3, 4), exclude=xs[:1])
        return (f"({sequence(xs)}) & ({sequence(ys)})", "".join(xs) + "&" + "".join(ys))
    if family == "avoidance":
        xs = pick(rng, rng.randint(3, 4))
        p = pick(rng, 1, exclude=xs)[0]
        return sequence(xs, avoid=p), "".join(xs) + " avoiding " + p
    xs = pick(rng, rng.randint(3, 4))
    i = rng.randrange(len(xs) - 1)
    if rng.random() < 0.5:
        return sequence(xs, nexts=(i,)), "".join(xs) + f" X after {xs[i]}"
    p = pick(rng, 1, exclude=xs)[0]
    f = sequence(xs, avoid=p, nexts=(i,))
    return f, "".join(xs) + f" X after {xs[i]}, avoiding {p}"


def generate(n, seed):
    rng = random.Random(seed)
    seen = set()
    lines = []
    while len(lines) < n:
        family = FAMILIES[len(lines) % len(FAMILIES)]
        f, what = task(rng, family)
        if f in seen:
            continue
        seen.add(f)
        lines.append(f"{f}  # {family}: {what}")
    return lines


# The zero-shot benchmark's family (`--zero-shot DIR`): conjunctions of `F p` over
# 2..5 of the nine craft propositions (the eight objects and at_shelter), with 1..2
# orderings between disjoint pairs of them (none for the `none` shape). An ordering
# "y before x" is written per shape as
#   hard          (!x U y) & F x      x may not happen before y
#   soft          F (y & F x)         x at or after y
#   soft-strict   F (y & X F x)       x strictly after y
#   mixed         any of the three, drawn per pair
ZS_PROPS = LETTERS + ["s"]
ZS_NAME = dict(NAME, s="at_shelter")
ZS_SHAPES = ["hard", "soft", "soft-strict", "mixed", "none"]
ZS_TRAIN_SIZES = [10, 20, 30, 40, 50]
ZS_HELD_OUT = 100


def zs_pair(kind, y, x):
    """The conjunct saying y comes before x, and its letters."""
    Y, X = ZS_NAME[y], ZS_NAME[x]
    if kind == "hard":
        return [f"(!{X} U {Y})", f"F {X}"]
    if kind == "soft":
        return [f"F ({Y} & F {X})"]
    return [f"F ({Y} & X F {X})"]


def zs_task(rng, shape):
    """One task of `shape`: its formula and a canonical key (sorted conjuncts)."""
    n = rng.randint(2, 5)
    xs = rng.sample(ZS_PROPS, n)
    pairs = 0 if shape == "none" else rng.randint(1, min(2, n // 2))
    conj, what = [], []
    for i in range(pairs):
        y, x = xs[2 * i], xs[2 * i + 1]
        kind = rng.choice(["hard", "soft", "soft-strict"]) if shape == "mixed" else shape
        conj += zs_pair(kind, y, x)
        what.append(f"{y}<{x}" if kind == "soft" else f"{y}<<{x}" if kind == "soft-strict" else f"{y}!<{x}")
    for x in xs[2 * pairs:]:
        conj.append(f"F {ZS_NAME[x]}")
        what.append(x)
    conj.sort()
    return " & ".join(conj), " ".join(what)


def zs_draw(rng, shape, n, taken):
    """n new tasks of `shape` whose formulas are not in `taken` (which grows)."""
    out = []
    while len(out) < n:
        f, what = zs_task(rng, shape)
        if f in taken:
            continue
        taken.add(f)
        out.append(f"{f}  # {shape}: {what}")
    return out


def zero_shot(out_dir, seed):
    """Writes the benchmark: train-mixed-K.ltl (K = 10..50, each the first K of one
    draw of 50, so the sets are nested) and heldout-SHAPE.ltl (100 each), every
    formula distinct from every other in the family (conjuncts sorted, so a
    reordering is a duplicate)."""
    import os
    os.makedirs(out_dir, exist_ok=True)
    rng = random.Random(seed)
    taken = set()
    train = zs_draw(rng, "mixed", max(ZS_TRAIN_SIZES), taken)
    held = {s: zs_draw(rng, s, ZS_HELD_OUT, taken) for s in ZS_SHAPES}
    head = [
        "# lpopl task file: one co-safe LTL formula per line, '#' starts a comment.",
        f"# Generated by `python3 tasks/generate.py --zero-shot {out_dir} --seed {seed}`:",
        "# conjunctions of F p over 2-5 of the nine craft propositions with 0-2",
        "# orderings (hard !x U y, soft F (y & F x), soft-strict F (y & X F x)); the",
        "# comment: a letter per proposition, y<x soft, y<<x soft-strict, y!<x hard.",
    ]
    files = {f"train-mixed-{k}": train[:k] for k in ZS_TRAIN_SIZES}
    files.update({f"heldout-{s}": held[s] for s in ZS_SHAPES})
    for name, tasks in files.items():
        path = os.path.join(out_dir, name + ".ltl")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("\n".join(head + tasks) + "\n")
        print(f"{path}: {len(tasks)} tasks", file=sys.stderr)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="number of tasks [default: 50]")
    ap.add_argument("--seed", type=int, default=0, help="random seed [default: 0]")
    ap.add_argument("--out", help="output file [default: stdout]; with --held-out, the prefix")
    ap.add_argument("--held-out", type=int, metavar="K",
                    help="hold out every K-th task into a second file")
    ap.add_argument("--zero-shot", metavar="DIR",
                    help="write the zero-shot benchmark's task family into DIR (see below)")
    args = ap.parse_args(argv)
    if args.zero_shot:
        zero_shot(args.zero_shot, args.seed)
        return
    if args.n < 1:
        ap.error("--n must be positive")
    if args.held_out is not None and (args.held_out < 2 or not args.out):
        ap.error("--held-out needs K >= 2 and --out PREFIX")
    header = [
        "# lpopl task file: one co-safe LTL formula per line, '#' starts a comment.",
        f"# Generated by `python3 tasks/generate.py --n {args.n} --seed {args.seed}`:",
        "# in turn: a sequence F(x1 & F(x2 & ...)) of 3-5 objects, an interleaving of two",
        "# sequences (2-4 and 3-4 objects) joined by &, an avoidance sequence",
        "# !p U (x1 & !p U (x2 & ...)), and a sequence with one X step; over the craft",
        "# world's eight object propositions (see the script's doc).",
    ]
    lines = generate(args.n, args.seed)
    if args.held_out is not None:
        k = args.held_out
        parts = {
            "train": [t for i, t in enumerate(lines) if i % k != k - 1],
            "heldout": [t for i, t in enumerate(lines) if i % k == k - 1],
        }
        for part, tasks in parts.items():
            path = f"{args.out}-{part}.ltl"
            note = f"# The {part} part of `--held-out {k}`: {len(tasks)} of {args.n} tasks."
            with open(path, "w", encoding="utf-8") as fh:
                fh.write("\n".join(header + [note] + tasks) + "\n")
            print(f"{path}: {len(tasks)} tasks", file=sys.stderr)
        return
    text = "\n".join(header + lines) + "\n"
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main(sys.argv[1:])
