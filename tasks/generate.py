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

Usage: python3 tasks/generate.py [--n 50] [--seed 0] [--held-out K] [--out FILE]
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


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="number of tasks [default: 50]")
    ap.add_argument("--seed", type=int, default=0, help="random seed [default: 0]")
    ap.add_argument("--out", help="output file [default: stdout]; with --held-out, the prefix")
    ap.add_argument("--held-out", type=int, metavar="K",
                    help="hold out every K-th task into a second file")
    args = ap.parse_args(argv)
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
