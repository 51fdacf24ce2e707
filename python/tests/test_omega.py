"""LTL over infinite traces against Spot (PyPI ``spottl``, ``import spot``) as the
oracle: the limit-deterministic automaton ``lpopl ltl automaton F --semantics ltl
--hoa`` writes must have the language of Spot's own automaton for ``F``
(``spot.are_equivalent``) and be semi-deterministic (``spot.is_semi_deterministic``),
on the benchmark formulas and on random ones with every operator.
"""

import random

import pytest

spot = pytest.importorskip("spot")

PROPS = ("a", "b", "c", "d")
UNARY = ("!", "X", "F", "G")
BINARY = ("&", "|", "->", "<->", "xor", "U", "R", "W", "M")

# Patrols, response, persistence, each with or without safety (docs/ltl.md).
BENCHMARKS = (
    "GF a & GF b & GF c & GF d & G (!e & !f)",
    "GF (e & (!a U f))",
    "GF blue & GF green",
    "FG blue",
    "FG blue & F (yellow & F green)",
    "FG magenta & G !yellow",
    "G ((green | yellow) -> F blue) & FG (green | magenta)",
    "G (a -> F b)",
)


def random_formula(rng: random.Random, depth: int) -> str:
    """A random formula in Spot's syntax, fully parenthesised."""
    if depth <= 1 or rng.random() < 0.2:
        if rng.random() < 0.1:
            return rng.choice(("true", "false"))
        return rng.choice(PROPS)
    if rng.random() < 0.4:
        return f"{rng.choice(UNARY)} ({random_formula(rng, depth - 1)})"
    left, right = random_formula(rng, depth - 1), random_formula(rng, depth - 1)
    return f"({left}) {rng.choice(BINARY)} ({right})"


def random_formulas(n: int = 200, seed: int = 43) -> list:
    rng = random.Random(seed)
    return [random_formula(rng, 5) for _ in range(n)]


def ours(cli, formula: str):
    hoa = cli.ok("ltl", "automaton", formula, "--semantics", "ltl", "--hoa")
    return spot.automaton(hoa)


@pytest.mark.parametrize("formula", BENCHMARKS)
def test_benchmark_automata_are_right_and_semi_deterministic(cli, formula):
    aut = ours(cli, formula)
    assert spot.is_semi_deterministic(aut), formula
    assert spot.are_equivalent(aut, spot.translate(formula)), formula


def test_random_automata_are_right_and_semi_deterministic(cli):
    formulas = random_formulas()
    automata = [ours(cli, f) for f in formulas]
    wrong = [
        f
        for f, aut in zip(formulas, automata)
        if not (spot.is_semi_deterministic(aut) and spot.are_equivalent(aut, spot.translate(f)))
    ]
    assert wrong == [], wrong
    # The sample is not trivial: most formulas have a nontrivial automaton.
    assert sum(aut.num_states() > 1 for aut in automata[:50]) > 10


def test_a_written_automaton_is_read_back_by_spot_and_by_lpopl(cli, tmp_path):
    formula = "G ((green | yellow) -> F blue) & FG (green | magenta)"
    hoa = cli.ok("ltl", "automaton", formula, "--semantics", "ltl", "--hoa")
    # Spot's own automaton, made state-based Büchi, read by lpopl (Spot's is
    # semi-deterministic here too), has the same language as ours.
    theirs = spot.translate(formula, "BA")
    assert spot.is_semi_deterministic(theirs)
    path = tmp_path / "spot.hoa"
    path.write_text(theirs.to_str("hoa"))
    back = cli.ok("ltl", "automaton", "--from-hoa", str(path), "--hoa")
    assert spot.are_equivalent(spot.automaton(back), spot.automaton(hoa))
