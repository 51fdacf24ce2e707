#!/usr/bin/env python3
"""Writes sets of co-safe LTL tasks over the craft and letter worlds' propositions.

The craft world's tasks (the letter world's are at the end of this doc) are in
the style of the transfer literature on LTL tasks (LTL2Action, Vaezipoor et al.
2021; Leon et al.'s systematic generalisation; the paper's own sequence and
interleaving sets): over the eight object propositions `a`..`h` (got_wood,
used_toolshed, used_workbench, got_grass, used_factory, got_iron, used_bridge,
used_axe) each task is one of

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

The LetterWorld sets (propositions `a`..`l`, the twelve letters of `lpopl::env::letter`):

- `--letter-train [--out FILE]` writes the training family, tasks/letter-train.ltl
  (156 tasks, no randomness): `F x` for each letter x, `!y U x` for each ordered
  pair of distinct letters, and `!(...every other letter...) U x` for each x;
  with `--pairs`, also `F (x & F y)` for each ordered pair (288 tasks, the
  study's larger family, tasks/letter-train-pairs.ltl).
- `--letter DIR [--seed 0]` writes the held-out sets `DIR/heldout-SHAPE.ltl` (50
  tasks each) and `DIR/nonmyopic.ltl` (20 tasks); tasks/letter/ holds the output of
  `python3 tasks/generate.py --letter tasks/letter --seed 0`. The shapes (the length
  is the number of reach steps, cycled over the range shown):
  - `reach`: `F (x1 & F (x2 & ...))` over distinct letters, length 2-4 (a length of
    1 is a training task);
  - `avoid`: `!p1 U (x1 & (!p2 U (x2 & ...)))`, each step avoiding one or two letters
    (`!(p | q) U x`) other than its own target and the previous one, length 1-4 (of
    length 1, only tasks avoiding two letters: `!y U x` is a training task);
  - `disjunction`: half sequences whose steps are letters or disjunctions of 2-3
    letters (at least one disjunction; consecutive steps share no letter), e.g.
    `F ((a | c) & F b)`, half alternatives `F ... | F ...` of two reach sequences
    (the longer one of the length), e.g. `F (a & F b) | F c`, length 1-4;
  - `nested`: half sequences mixing `F` and `!p U` steps (at least one of each), e.g.
    `F (a & (!b U c))`, half conjunctions of two sequences whose lengths add up to
    the length and whose targets share no letter, e.g. `F (a & (!b U c)) & F d`,
    that one walk can satisfy together (not `(!a U b) & (!b U a)`), length 2-4.
  `nonmyopic.ltl` holds 10 tasks `F (x & F z) | F (y & F z)` and 10 `F x & F y`,
  where the better order depends on the layout. Disjunctions, alternatives and
  conjuncts are written in sorted order, and no formula appears twice in the five
  files or equals a training task or one of the five DeepLTL benchmark tasks
  (tasks/letter-bench.ltl); alternatives that differ only in their first step count
  as the sequence whose first step is their disjunction.

The zones world's held-out set (`--zones DIR [--seed 0]`, tasks/zones/ holds the
output of `python3 tasks/generate.py --zones tasks/zones --seed 0`):
`DIR/heldout.ltl`, 50 tasks of the shapes of DeepLTL's six zone tasks
(tasks/zones-bench.ltl) over the other assignments of the four colours, 9 of each
shape (5 of `F (x | y) & F z & F w`, which has only 5 others): `F (x & (!y U z)) &
F w`, `F x & (!x U (y & F z))`, `F (x | y) & F z & F w`, `!(x | y) U (z & F w)`,
`!x U ((y | z) & (!x U w))` and `((x | y) -> (!z U w)) U z`. Disjunctions and
the unordered conjunction are written in sorted order; no task equals a training
task (tasks/zones-train.ltl) or a benchmark task, up to those orders.

Usage: python3 tasks/generate.py [--n 50] [--seed 0] [--held-out K] [--out FILE]
       python3 tasks/generate.py --zero-shot DIR [--seed 0]
       python3 tasks/generate.py --letter-train [--out FILE]
       python3 tasks/generate.py --letter DIR [--seed 0]
       python3 tasks/generate.py --zones DIR [--seed 0]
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


# The LetterWorld sets (`--letter-train`, `--letter DIR`): formulas over the twelve
# letters, one proposition each.
LW_LETTERS = list("abcdefghijkl")
# The five finite-horizon LetterWorld tasks of DeepLTL (Jackermeier & Abate, ICLR
# 2025), as in tasks/letter-bench.ltl; no held-out task may equal one of them.
LW_BENCH = [
    "F (a & (!b U c)) & F d",
    "F d & (!f U (d & F b))",
    "F ((a | c | j) & F b) & F (c & F d) & F k",
    "!a U (b & (!c U (d & (!e U f))))",
    "((a | b | c | d) -> F (e & F (f & F g))) U (h & F i)",
]
LW_SHAPES = ["reach", "avoid", "disjunction", "nested"]
LW_LENGTHS = {"reach": [3, 4], "avoid": [1, 2, 3, 4],
              "disjunction": [1, 2, 3, 4], "nested": [2, 3, 4]}
LW_HELD_OUT = 50
LW_NONMYOPIC = 10


def lw_train(names=LW_LETTERS):
    """The training family over `names`: reach, reach-avoid and reach-avoiding-all."""
    reach = [f"F {x}  # reach {x}" for x in names]
    pairs = [f"!{y} U {x}  # reach {x} avoiding {y}"
             for x in names for y in names if y != x]
    every = [f"!({' | '.join(y for y in names if y != x)}) U {x}  # reach {x} avoiding all"
             for x in names]
    return reach + pairs + every


ZONE_COLOURS = ["red", "green", "blue", "yellow"]


def zones_train_text():
    """The text of tasks/zones-train.ltl: the letter world's primitives over the zones."""
    head = [
        "# lpopl task file for the zones world: one co-safe LTL formula per line,",
        "# '#' starts a comment.",
        "# Generated by `python3 tasks/generate.py --zones-train --out tasks/zones-train.ltl`.",
        "# The training family for zero-shot zone tasks on random layouts, 20 primitives",
        "# over the four colours, each its own only sub-task: reach `F x` (4), reach-avoid",
        "# `!y U x` for each ordered pair of colours (12), and reach avoiding the other",
        "# three `!(...) U x` (4). Benchmark tasks: tasks/zones-bench.ltl.",
    ]
    return "\n".join(head + lw_train(ZONE_COLOURS)) + "\n"


def lw_or(letters):
    """A letter, or a parenthesised disjunction of letters in sorted order."""
    letters = sorted(letters)
    return letters[0] if len(letters) == 1 else f"({' | '.join(letters)})"


def lw_is_until(f):
    """Whether `f` has `U` at its top level (outside every parenthesis)."""
    depth = 0
    for i, ch in enumerate(f):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and f.startswith(" U ", i):
            return True
    return False


def lw_paren(f):
    """`f` parenthesised when it is a `U` formula, as an operand of `&` or `|`."""
    return f"({f})" if lw_is_until(f) else f


def lw_sequence(steps):
    """A sequence of steps (targets, avoided): each step is `F t` or, when it avoids
    letters, `!p U t` / `!(p | q) U t`, and t holds the rest: `t & rest`."""
    out = None
    for targets, avoided in reversed(steps):
        body = lw_or(targets)
        if out is not None:
            body = f"({body} & {lw_paren(out)})"
        if avoided:
            out = f"!{lw_or(avoided)} U {body}"
        else:
            out = f"F {body}"
    return out


def lw_join(op, parts):
    """Sorted operands joined by ` & ` or ` | `, each `U` operand parenthesised."""
    return f" {op} ".join(sorted(lw_paren(p) for p in parts))


def lw_describe(steps):
    """The comment for a sequence: targets in order, `!` before avoided letters."""
    return " ".join("|".join(sorted(t)) + (f"!{''.join(sorted(a))}" if a else "")
                    for t, a in steps)


def lw_avoided(rng, steps, i, k):
    """k letters for step i to avoid: neither its targets nor the previous step's."""
    banned = set(steps[i][0]) | (set(steps[i - 1][0]) if i else set())
    return rng.sample([x for x in LW_LETTERS if x not in banned], k)


def lw_steps(rng, n, avoid_p=0.0, disj_p=0.0):
    """n steps: targets a letter (or, with probability disj_p, a disjunction of 2-3
    letters, none in the previous step), each step avoiding 1-2 letters with
    probability avoid_p."""
    steps = []
    for i in range(n):
        prev = set(steps[-1][0]) if steps else set()
        used = {t for s in steps for t in s[0] if len(s[0]) == 1}
        pool = [x for x in LW_LETTERS if x not in prev and x not in used]
        k = rng.choice([2, 3]) if rng.random() < disj_p else 1
        steps.append([rng.sample(pool, k), []])
    for i in range(n):
        if rng.random() < avoid_p:
            steps[i][1] = lw_avoided(rng, steps, i, rng.choice([1, 2]))
    return steps


def lw_task(rng, shape, n, kind):
    """One held-out task of `shape` with n reach steps (`kind` 0 or 1 picks the half
    of the disjunction and nested shapes): its formula and comment."""
    if shape == "reach":
        steps = lw_steps(rng, n)
        return lw_sequence(steps), lw_describe(steps)
    if shape == "avoid":
        steps = lw_steps(rng, n, avoid_p=1.0)
        return lw_sequence(steps), lw_describe(steps)
    if shape == "disjunction" and kind == 0:
        steps = lw_steps(rng, n, disj_p=0.5)
        if all(len(t) == 1 for t, _ in steps):
            return None
        return lw_sequence(steps), "steps " + lw_describe(steps)
    if shape == "disjunction":
        a, b = lw_steps(rng, n), lw_steps(rng, rng.randint(1, n))
        if lw_sequence(a) == lw_sequence(b):
            return None
        return lw_alternatives(a, b)
    if kind == 0:
        steps = lw_steps(rng, n, avoid_p=0.5)
        kinds = {bool(a) for _, a in steps}
        if len(kinds) < 2:
            return None
        return lw_sequence(steps), "mixed " + lw_describe(steps)
    n1 = rng.randint(1, n - 1)
    a = lw_steps(rng, n1, avoid_p=0.5, disj_p=0.25)
    b = lw_steps(rng, n - n1, avoid_p=0.5, disj_p=0.25)
    if {x for t, _ in a for x in t} & {x for t, _ in b for x in t}:
        return None
    if not lw_satisfiable(a, b):
        return None
    a, b = sorted([a, b], key=lambda s: lw_paren(lw_sequence(s)))
    fa, fb = lw_sequence(a), lw_sequence(b)
    if fa == fb:
        return None
    return lw_join("&", [fa, fb]), f"{lw_describe(a)} and {lw_describe(b)}"


def lw_advance(steps, i, x):
    """The sequence's next step index once the agent stands on letter x at step i
    (len(steps) when done), or None when x falsifies it."""
    if i == len(steps) or x in steps[i][0]:
        return min(i + 1, len(steps))
    return None if x in steps[i][1] else i


def lw_satisfiable(a, b):
    """Whether some walk over single letters satisfies both sequences (it may not:
    `(!a U b) & (!b U a)`)."""
    seen, todo = {(0, 0)}, [(0, 0)]
    while todo:
        i, j = todo.pop()
        if (i, j) == (len(a), len(b)):
            return True
        for x in LW_LETTERS:
            nxt = (lw_advance(a, i, x), lw_advance(b, j, x))
            if None not in nxt and nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return False


def lw_alternatives(a, b):
    """`F ... | F ...` of two reach sequences, its comment, and, when they differ
    only in their first step, the equivalent sequence whose first step is the
    disjunction (`F (x & F z) | F (y & F z)` is `F ((x | y) & F z)`), which counts as
    the same formula."""
    a, b = sorted([a, b], key=lambda s: lw_paren(lw_sequence(s)))
    f = lw_join("|", [lw_sequence(a), lw_sequence(b)])
    same = [f]
    if len(a) == len(b) and a[1:] == b[1:]:
        same.append(lw_sequence([[a[0][0] + b[0][0], []]] + a[1:]))
    return f, f"{lw_describe(a)} or {lw_describe(b)}", same


def lw_draw(rng, shape, taken):
    """The held-out set of `shape`: LW_HELD_OUT tasks, lengths and halves cycled,
    none in `taken` (which grows)."""
    lengths = LW_LENGTHS[shape]
    out = []
    while len(out) < LW_HELD_OUT:
        i = len(out)
        n = lengths[i % len(lengths)]
        kind = (i // len(lengths)) % 2
        t = lw_task(rng, shape, n, kind)
        if t is None:
            continue
        same = t[2] if len(t) > 2 else [t[0]]
        if any(f in taken for f in same):
            continue
        taken.update(same)
        out.append(f"{t[0]}  # {shape}, length {n}: {t[1]}")
    return out


def lw_nonmyopic(rng, taken):
    """Tasks whose best order depends on where the letters lie: 10 of
    `F (x & F z) | F (y & F z)`, then 10 of `F x & F y`."""
    out = []
    while len(out) < 2 * LW_NONMYOPIC:
        if len(out) < LW_NONMYOPIC:
            x, y, z = rng.sample(LW_LETTERS, 3)
            f, _, same = lw_alternatives([[[x], []], [[z], []]], [[[y], []], [[z], []]])
            what = f"{min(x, y)} or {max(x, y)}, then {z}"
        else:
            x, y = rng.sample(LW_LETTERS, 2)
            f = lw_join("&", [f"F {x}", f"F {y}"])
            same = [f]
            what = f"{min(x, y)} and {max(x, y)} in either order"
        if any(g in taken for g in same):
            continue
        taken.update(same)
        out.append(f"{f}  # {what}")
    return out


def letter(out_dir, seed):
    """Writes the LetterWorld held-out sets heldout-SHAPE.ltl and nonmyopic.ltl."""
    import os
    os.makedirs(out_dir, exist_ok=True)
    rng = random.Random(seed)
    pairs = letter_train_text(pairs=True).splitlines()
    taken = {t.split("  #")[0] for t in pairs if not t.startswith("#")} | set(LW_BENCH)
    files = {f"heldout-{s}": lw_draw(rng, s, taken) for s in LW_SHAPES}
    files["nonmyopic"] = lw_nonmyopic(rng, taken)
    what = {
        "reach": "reach sequences F (x1 & F (x2 & ...)) of 3-4 distinct letters (every\n"
                 "# two-letter one is a training task)",
        "avoid": "reach-avoid sequences !p1 U (x1 & (!p2 U (x2 & ...))), 1-4 steps,\n"
                 "# each avoiding one or two letters",
        "disjunction": "sequences of 1-4 steps with disjunctions of 2-3 letters, and\n"
                       "# alternatives F ... | F ... of two reach sequences",
        "nested": "sequences of 2-4 steps mixing F and !p U, and conjunctions of two\n"
                  "# sequences with 2-4 steps between them",
        "nonmyopic": "F (x & F z) | F (y & F z) and F x & F y: which order is shorter\n"
                     "# depends on the layout",
    }
    for name, tasks in files.items():
        kind = name.removeprefix("heldout-")
        head = [
            "# lpopl task file for the letter world: one co-safe LTL formula per line,",
            "# '#' starts a comment.",
            f"# Generated by `python3 tasks/generate.py --letter {out_dir} --seed {seed}`:",
            f"# {what[kind]}.",
            "# See the script's doc. No task is a training task (tasks/letter-train-pairs.ltl),",
            "# a DeepLTL benchmark task (tasks/letter-bench.ltl) or in another file here.",
        ]
        path = os.path.join(out_dir, name + ".ltl")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("\n".join(head + tasks) + "\n")
        print(f"{path}: {len(tasks)} tasks", file=sys.stderr)


# The zones held-out set (`--zones DIR`): the shapes of DeepLTL's six zone tasks
# (tasks/zones-bench.ltl), each over other assignments of the four colours. In a
# template, {0}..{3} are distinct colours; a disjunction or an unordered
# conjunction is written in sorted order, so that two assignments that give one
# formula count once.
ZONES_BENCH = [
    "F (green & (!blue U yellow)) & F red",
    "F blue & (!blue U (green & F yellow))",
    "F (blue | green) & F yellow & F red",
    "!(red | yellow) U (blue & F green)",
    "!green U ((blue | red) & (!green U yellow))",
    "((green | blue) -> (!yellow U red)) U yellow",
]
ZONES_HELD_OUT = 50
# Per shape: its name, the formula of a colour assignment c (four distinct
# colours), the groups of positions whose order means nothing (a disjunction's, an
# unordered conjunction's), and how many tasks to draw.
ZONES_SHAPES = [
    ("reach-avoid and reach",
     lambda c: f"F ({c[0]} & (!{c[1]} U {c[2]})) & F {c[3]}", [], 9),
    ("avoid the last goal until the first",
     lambda c: f"F {c[0]} & (!{c[0]} U ({c[1]} & F {c[2]}))", [], 9),
    ("reach a disjunction and two colours",
     lambda c: f"F ({c[0]} | {c[1]}) & F {c[2]} & F {c[3]}", [(0, 1), (2, 3)], 5),
    ("avoid two until a sequence",
     lambda c: f"!({c[0]} | {c[1]}) U ({c[2]} & F {c[3]})", [(0, 1)], 9),
    ("avoid one through two goals",
     lambda c: f"!{c[0]} U (({c[1]} | {c[2]}) & (!{c[0]} U {c[3]}))", [(1, 2)], 9),
    ("conditional until",
     lambda c: f"(({c[0]} | {c[1]}) -> (!{c[2]} U {c[3]})) U {c[2]}", [(0, 1)], 9),
]


def zones_canonical(c, groups):
    """The assignment c with each group's colours in sorted order."""
    c = list(c)
    for g in groups:
        for i, x in zip(g, sorted(c[k] for k in g)):
            c[i] = x
    return tuple(c)


def zones(out_dir, seed):
    """Writes the zones held-out set DIR/heldout.ltl: ZONES_HELD_OUT tasks of the
    benchmark's six shapes, none a training or benchmark task."""
    import itertools
    import os
    os.makedirs(out_dir, exist_ok=True)
    rng = random.Random(seed)
    taken = {t.split("  #")[0] for t in lw_train(ZONE_COLOURS)} | set(ZONES_BENCH)
    tasks = []
    for what, shape, groups, n in ZONES_SHAPES:
        perms = list(itertools.permutations(ZONE_COLOURS))
        # An assignment is out when any ordering of its groups is a taken formula.
        out = {zones_canonical(p, groups) for p in perms if shape(p) in taken}
        keys = sorted({zones_canonical(p, groups) for p in perms} - out)
        if len(keys) < n:
            sys.exit(f"shape `{what}` has {len(keys)} new formulas, fewer than {n}")
        tasks += [f"{shape(k)}  # {what}" for k in rng.sample(keys, n)]
    assert len(tasks) == ZONES_HELD_OUT
    head = [
        "# lpopl task file for the zones world: one co-safe LTL formula per line,",
        "# '#' starts a comment.",
        f"# Generated by `python3 tasks/generate.py --zones {out_dir} --seed {seed}`:",
        "# the shapes of DeepLTL's six zone tasks over other assignments of the colours.",
        "# No task is a training task (tasks/zones-train.ltl) or a benchmark task",
        "# (tasks/zones-bench.ltl), up to the order of a disjunction or conjunction.",
    ]
    path = os.path.join(out_dir, "heldout.ltl")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(head + tasks) + "\n")
    print(f"{path}: {len(tasks)} tasks", file=sys.stderr)


def letter_train_text(pairs=False):
    """The text of tasks/letter-train.ltl (with `pairs`, tasks/letter-train-pairs.ltl)."""
    if pairs:
        return "\n".join([
            "# lpopl task file for the letter world: one co-safe LTL formula per line,",
            "# '#' starts a comment.",
            "# Generated by `python3 tasks/generate.py --letter-train --pairs --out tasks/letter-train-pairs.ltl`.",
            "# The 156 primitives of tasks/letter-train.ltl and the 132 two-letter sequences",
            "# `F (x & F y)` (docs/benchmarks.md: a larger training family).",
        ] + lw_train() + [f"F ({x} & F {y})  # {x} then {y}"
                          for x in LW_LETTERS for y in LW_LETTERS if y != x]) + "\n"
    head = [
        "# lpopl task file for the letter world: one co-safe LTL formula per line,",
        "# '#' starts a comment.",
        "# Generated by `python3 tasks/generate.py --letter-train --out tasks/letter-train.ltl`.",
        "# The training family for zero-shot LetterWorld tasks, 156 primitives over the",
        "# letters a-l, each its own only sub-task: reach `F x` for each letter x (12),",
        "# reach-avoid `!y U x` for each ordered pair of distinct letters (132), and",
        "# reach avoiding every other letter `!(...) U x` (12). Held-out and benchmark",
        "# tasks: tasks/letter/ and tasks/letter-bench.ltl.",
    ]
    return "\n".join(head + lw_train()) + "\n"


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="number of tasks [default: 50]")
    ap.add_argument("--seed", type=int, default=0, help="random seed [default: 0]")
    ap.add_argument("--out", help="output file [default: stdout]; with --held-out, the prefix")
    ap.add_argument("--held-out", type=int, metavar="K",
                    help="hold out every K-th task into a second file")
    ap.add_argument("--zero-shot", metavar="DIR",
                    help="write the zero-shot benchmark's task family into DIR (see below)")
    ap.add_argument("--letter-train", action="store_true",
                    help="write the LetterWorld training family (to --out or stdout)")
    ap.add_argument("--pairs", action="store_true",
                    help="with --letter-train: add the two-letter sequences")
    ap.add_argument("--zones-train", action="store_true",
                    help="write the zones world's training family (to --out or stdout)")
    ap.add_argument("--letter", metavar="DIR",
                    help="write the LetterWorld held-out sets into DIR (see below)")
    ap.add_argument("--zones", metavar="DIR",
                    help="write the zones world's held-out set into DIR (see below)")
    args = ap.parse_args(argv)
    if args.zero_shot:
        zero_shot(args.zero_shot, args.seed)
        return
    if args.letter:
        letter(args.letter, args.seed)
        return
    if args.zones:
        zones(args.zones, args.seed)
        return
    if args.letter_train or args.zones_train:
        text = letter_train_text(args.pairs) if args.letter_train else zones_train_text()
        if args.out:
            with open(args.out, "w", encoding="utf-8") as fh:
                fh.write(text)
        else:
            sys.stdout.write(text)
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
