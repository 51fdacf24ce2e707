"""Sizes of lpopl's limit-deterministic automata against Spot's (docs/ltl.md).

For the benchmark formulas and 200 random ones (seed 43, every operator, depth at
most 5, the formulas of python/tests/test_omega.py), prints the states of lpopl's
automaton (`lpopl ltl automaton F --semantics ltl --json`), of Spot's state-based
Büchi automaton (`spot.translate(f, 'BA')`, as `ltl2tgba -B`), of Spot's
transition-based one (`spot.translate(f, 'Buchi')`) and of Spot's semi-deterministic
one (`spot.translate(f, 'Buchi', 'Deterministic')`, which is deterministic when a
deterministic Büchi automaton exists, and is counted only when it is
semi-deterministic), then the median and worst ratio of lpopl's size to each.

Run from the repository's root with Spot (PyPI `spottl`) and pytest installed:

    LPOPL_BIN=target/debug/lpopl python docs/studies/ldba_sizes.py
"""

import json
import os
import statistics
import subprocess
import sys

import spot

# The formulas are the oracle test's, so the study measures what the test checks.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python", "tests"))
from test_omega import BENCHMARKS, random_formulas  # noqa: E402

LPOPL = os.environ.get("LPOPL_BIN", "target/debug/lpopl")

def sizes(f):
    out = subprocess.run(
        [LPOPL, "ltl", "automaton", f, "--semantics", "ltl", "--json"],
        capture_output=True, text=True, check=True,
    )
    ours = json.loads(out.stdout)["states"]
    ba = spot.translate(f, "BA").num_states()
    tba = spot.translate(f, "Buchi").num_states()
    det = spot.translate(f, "Buchi", "Deterministic")
    sd = det.num_states() if spot.is_semi_deterministic(det) else None
    return ours, ba, tba, sd


def summary(name, rows):
    for col, label in ((1, "Spot -B (BA)"), (2, "Spot TBA"), (3, "Spot SD")):
        ratios = [r[0] / r[col] for r in rows if r[col]]
        print(
            f"{name}: lpopl / {label}: median {statistics.median(ratios):.2f}, "
            f"worst {max(ratios):.2f} (over {len(ratios)} formulas)"
        )


def main():
    print(f"{'formula':56} {'lpopl':>5} {'BA':>4} {'TBA':>4} {'SD':>4}")
    bench = []
    for f in BENCHMARKS:
        r = sizes(f)
        bench.append(r)
        sd = "-" if r[3] is None else r[3]
        print(f"{f:56} {r[0]:>5} {r[1]:>4} {r[2]:>4} {sd:>4}")
    rand = [sizes(f) for f in random_formulas()]
    not_sd = sum(r[3] is None for r in rand)
    print(f"random: 200 formulas; Spot's SD translation not semi-deterministic on {not_sd}")
    print(f"random: lpopl states: median {statistics.median(r[0] for r in rand)}, "
          f"largest {max(r[0] for r in rand)}")
    summary("benchmarks", bench)
    summary("random", rand)


if __name__ == "__main__":
    main()
