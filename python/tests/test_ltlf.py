"""LTLf against an independent evaluator: FLLOAT (PyPI ``flloat``), which evaluates
LTLf formulas on finite traces by their recursive semantics, not by progression.

For random formulas with every operator and random traces, ``check`` under LTLf must
say satisfied at the first step k at which FLLOAT says the first k labels satisfy
the formula, and falsified at the first step after which no continuation does
(FLLOAT finds the continuations, searched up to a few steps: a continuation it finds
refutes a falsification; one it cannot find within the bound is searched further).
"""

import itertools
import random

import pytest

import lpopl

flloat = pytest.importorskip("flloat.parser.ltlf")

PROPS = ("a", "b")
LABELS = [frozenset(c) for n in range(3) for c in itertools.combinations(PROPS, n)]

UNARY = ("!", "X", "X[!]", "WX", "F", "G")
BINARY = ("&", "|", "->", "<->", "U", "R", "W", "M")


def random_formula(rng: random.Random, depth: int):
    """A syntax tree: ("p", name) | ("c", bool) | (op, child) | (op, left, right)."""
    if depth == 0 or rng.random() < 0.25:
        if rng.random() < 0.1:
            return ("c", rng.random() < 0.5)
        return ("p", rng.choice(PROPS))
    if rng.random() < 0.45:
        return (rng.choice(UNARY), random_formula(rng, depth - 1))
    return (rng.choice(BINARY), random_formula(rng, depth - 1), random_formula(rng, depth - 1))


def spot(f) -> str:
    """The formula in lpopl's (Spot's) syntax."""
    if f[0] == "p":
        return f[1]
    if f[0] == "c":
        return "true" if f[1] else "false"
    if len(f) == 2:
        return f"{f[0]} ({spot(f[1])})"
    return f"({spot(f[1])}) {f[0]} ({spot(f[2])})"


def fl(f) -> str:
    """The formula in FLLOAT's syntax; W and M, which FLLOAT lacks, by their
    definitions: a W b = (a U b) | G a, a M b = b U (a & b)."""
    if f[0] == "p":
        return f[1]
    if f[0] == "c":
        return "true" if f[1] else "false"
    if len(f) == 2:
        op = {"X[!]": "X"}.get(f[0], f[0])
        return f"{op}({fl(f[1])})"
    a, b = fl(f[1]), fl(f[2])
    if f[0] == "W":
        return f"(({a}) U ({b})) | G({a})"
    if f[0] == "M":
        return f"({b}) U (({a}) & ({b}))"
    return f"(({a}) {f[0]} ({b}))"


def fl_trace(labels):
    return [{p: p in label for p in PROPS} for label in labels]


class Oracle:
    """FLLOAT's answers for one formula."""

    def __init__(self, text: str) -> None:
        self.f = flloat.LTLfParser()(text)

    def holds(self, labels) -> bool:
        return bool(labels) and self.f.truth(fl_trace(labels), 0)

    def continuable(self, prefix, bound: int) -> bool:
        """Some non-empty continuation of at most ``bound`` steps satisfies it."""
        for n in range(1, bound + 1):
            for w in itertools.product(LABELS, repeat=n):
                if self.holds(list(prefix) + list(w)):
                    return True
        return False

    def satisfiable(self) -> bool:
        return self.continuable([], 4)


def agrees(oracle: Oracle, trace, status: str, step) -> bool:
    """Whether FLLOAT agrees with lpopl's (status, step): no earlier prefix
    satisfies the formula and each has a continuation that does (searched up to 3
    steps, then 4); at ``step``, the prefix satisfies it, or none of its
    continuations of up to 3 steps does."""
    end = len(trace) if step is None else step - 1
    for k in range(1, end + 1):
        prefix = trace[:k]
        if oracle.holds(prefix):
            return False
        if not oracle.continuable(prefix, 3) and not oracle.continuable(prefix, 4):
            return False
    if status == "satisfied":
        return oracle.holds(trace[:step])
    if status == "falsified":
        prefix = trace[:step]
        return not oracle.holds(prefix) and not oracle.continuable(prefix, 3)
    return status == "pending"


def cases(n: int, seed: int):
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        f = random_formula(rng, rng.randint(1, 3))
        trace = [rng.choice(LABELS) for _ in range(rng.randint(1, 5))]
        out.append((f, trace))
    return out


def test_check_agrees_with_flloat_on_random_formulas_and_traces():
    checked = 0
    refused = 0
    seen_ops = set()
    statuses = {"satisfied": 0, "falsified": 0, "pending": 0}
    for f, trace in cases(1200, seed=7):
        oracle = Oracle(fl(f))
        text = spot(f)
        try:
            formula = lpopl.Formula(text, semantics="ltlf")
        except lpopl.LtlError as e:
            # Refused only when no finite trace satisfies it.
            assert "no finite trace satisfies" in str(e), text
            assert not oracle.satisfiable(), text
            refused += 1
            continue
        r = lpopl.check(formula, [sorted(label) for label in trace])
        assert agrees(oracle, trace, r.status, r.step), f"{text} on {trace}: {r!r}"
        statuses[r.status] += 1
        checked += 1
        stack = [f]
        while stack:
            g = stack.pop()
            if g[0] not in ("p", "c"):
                seen_ops.add(g[0])
                stack.extend(g[1:])
    assert checked >= 1000, (checked, refused)
    assert seen_ops == set(UNARY) | set(BINARY)
    # Every outcome occurs often enough to count.
    assert min(statuses.values()) >= 50, statuses


def test_the_cli_agrees_with_check(cli):
    for f, trace in cases(40, seed=11):
        text = spot(f)
        try:
            lpopl.Formula(text, semantics="ltlf")
        except lpopl.LtlError:
            continue
        t = ";".join(",".join(sorted(label)) for label in trace)
        got = cli.json("ltl", "check", "--semantics", "ltlf", text, "--trace", t, "--json")
        r = lpopl.check(text, t, semantics="ltlf")
        assert (got["status"], got["step"]) == (r.status, r.step), text


def test_semantics_arguments():
    f = lpopl.Formula("F (a & X true)", semantics="ltlf")
    assert f.semantics == "ltlf" and str(f) == "F (a & X true)"
    assert lpopl.Formula("F (a & X true)").semantics == "cosafe"
    assert str(lpopl.Formula("F (a & X true)")) == "F a"
    assert lpopl.Formula("F a", semantics="ltlf") != lpopl.Formula("F a")
    assert lpopl.check(f, "a;b").step == 2
    assert lpopl.check("F (a & X true)", "a;b").step == 1
    with pytest.raises(lpopl.LtlError, match="or use --semantics ltlf"):
        lpopl.Formula("G a")
    with pytest.raises(ValueError, match="unknown semantics"):
        lpopl.Formula("F a", semantics="ctl")
    sub = lpopl.subtasks(["G !b & F (a & X true)"], semantics="ltlf")
    assert len(sub) == 2 and all(s.semantics == "ltlf" for s in sub), sub
    import pickle

    assert pickle.loads(pickle.dumps(f)) == f


def test_craft_env_under_ltlf_ends_the_episode_as_the_cosafe_safety_set():
    path = str(lpopl_repo() / "tasks" / "safety-ltlf.ltl")
    lf = lpopl.CraftEnv(map=0, task=0, tasks=path, semantics="ltlf")
    co = lpopl.CraftEnv(map=0, task=0, tasks="safety")
    rng = random.Random(3)
    for episode in range(5):
        lf.reset(seed=episode)
        co.reset(seed=episode)
        for _ in range(300):
            a = rng.randrange(4)
            _, r1, t1, u1, _ = lf.step(a)
            _, r2, t2, u2, _ = co.step(a)
            assert (r1, t1, u1) == (r2, t2, u2)
            if t1:
                break
    assert lpopl.optimal_steps(0, path, semantics="ltlf") == lpopl.optimal_steps(0, "safety")


def lpopl_repo():
    from pathlib import Path

    return Path(__file__).resolve().parents[2]
