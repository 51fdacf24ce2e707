"""Formulas, progression, check and sub-tasks agree with the CLI."""

import json
import pickle
import random

import pytest

import lpopl
from lpopl import Formula, LtlError

PROPS = ["a", "b", "c"]


def random_formula(rng: random.Random, depth: int) -> str:
    """A random formula over a, b, c in Spot's syntax; mostly co-safe, sometimes not
    (negated temporal subformulas, G/R/W), so errors are compared too."""
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        if r < 0.08:
            return rng.choice(["true", "false", "1", "0"])
        if r < 0.3:
            return "!" + rng.choice(PROPS)
        return rng.choice(PROPS)
    op = rng.choices(
        ["&", "|", "->", "<->", "xor", "U", "M", "X", "F", "!", "G", "R", "W"],
        weights=[6, 6, 2, 1, 1, 5, 1, 3, 5, 1, 0.3, 0.3, 0.3],
    )[0]
    if op in ("X", "F", "G"):
        return f"{op} {random_formula(rng, depth - 1)}"
    if op == "!":
        return f"!({random_formula(rng, depth - 1)})"
    a = random_formula(rng, depth - 1)
    b = random_formula(rng, depth - 1)
    return f"({a} {op} {b})"


def random_label(rng: random.Random) -> list[str]:
    # `d` is a name no formula mentions: simply not one of its props.
    return [p for p in PROPS + ["d"] if rng.random() < 0.35]


def cli_error(out) -> str:
    assert out.returncode == 1 and out.stdout == "", out
    assert out.stderr.startswith("error: "), out.stderr
    return out.stderr[len("error: ") :].rstrip("\n")


def test_parse_progress_check_agree_with_the_cli_on_random_formulas(cli):
    rng = random.Random(20180710)
    parsed = errors = 0
    for _ in range(200):
        text = random_formula(rng, rng.randint(1, 5))
        out = cli.run("ltl", "parse", text)
        try:
            f = Formula(text)
        except LtlError as e:
            assert cli_error(out) == str(e), text
            errors += 1
            continue
        assert out.returncode == 0, (text, out.stderr)
        assert str(f) == out.stdout.rstrip("\n"), text
        # Identity across stores: the printed formula parses back to the same one.
        assert Formula(str(f)) == f and hash(Formula(str(f))) == hash(f), text
        parsed += 1

        label = random_label(rng)
        progressed = cli.ok("ltl", "progress", text, "--label", ",".join(label)).rstrip("\n")
        g = f.progress(label)
        assert str(g) == progressed, (text, label)
        assert g == Formula(progressed), (text, label)
        assert f.progress(",".join(label)) == g

        trace = [random_label(rng) for _ in range(rng.randint(1, 6))]
        trace_text = ";".join(",".join(step) for step in trace)
        want = cli.json("ltl", "check", text, "--trace", trace_text, "--json")
        got = lpopl.check(text, trace)
        assert (got.status, got.step, str(got.formula)) == (
            want["status"],
            want["step"],
            want["formula"],
        ), (text, trace_text)
        assert got.formula.is_true == (got.status == "satisfied")
        assert got.formula.is_false == (got.status == "falsified")
        again = lpopl.check(f, trace_text)
        assert (again.status, again.step, again.formula) == (got.status, got.step, got.formula)
    # The generator must exercise both paths.
    assert parsed > 120 and errors > 5, (parsed, errors)


def test_props_is_the_set_of_names():
    assert Formula("F (a & F b) | c").props == frozenset({"a", "b", "c"})
    assert Formula("true").props == frozenset()
    assert Formula("a & (a | b)").props == frozenset({"a"})


def test_equality_and_hash_are_by_the_simplified_formula():
    a, b = Formula("a & b"), Formula("b & a")
    assert str(a) == "a & b" and str(b) == "b & a"
    assert a == b and hash(a) == hash(b)
    assert Formula("F b | F (a & F b)") == Formula("F b")
    assert Formula("F F a") == Formula("F a")
    assert Formula("F a") != Formula("F b")
    assert Formula("F a") != "F a"
    d = {Formula("F (a & F b)"): 1}
    assert d[Formula("F(a&F b)")] == 1
    assert Formula("F (a & F b)").progress({"a"}) in {Formula("F b")}


def test_true_and_false():
    t = Formula("F a").progress(["a"])
    assert t.is_true and not t.is_false and t == Formula("true") == Formula("1")
    f = Formula("!a U b").progress(["a"])
    assert f.is_false and f == Formula("false")
    assert Formula("F a").progress([]) == Formula("F a")


def test_repr_str_and_pickle():
    f = Formula("F (a & F b)")
    assert repr(f) == "Formula('F (a & F b)')"
    assert str(f) == "F (a & F b)"
    g = pickle.loads(pickle.dumps(f))
    assert g == f and str(g) == str(f)
    k = Formula("F a", props=["a", "b"])
    assert pickle.loads(pickle.dumps(k)) == k


def test_labels_may_be_any_iterable_or_a_comma_separated_string():
    f = Formula("F (a & F b)")
    g = Formula("F b")
    assert f.progress({"a"}) == f.progress(["a"]) == f.progress(("a", "c")) == g
    assert f.progress(frozenset({"a", "zz"})) == g
    assert f.progress("a, zz") == g
    assert f.progress("") == f
    assert f.progress(x for x in ["a"]) == g


def test_a_name_that_cannot_name_a_proposition_is_an_error():
    f = Formula("F a")
    for bad in (["F"], ["1x"], ["a-b"]):
        with pytest.raises(ValueError, match="not a valid proposition name"):
            f.progress(bad)
    with pytest.raises(TypeError):
        f.progress([1])
    with pytest.raises(TypeError):
        f.progress(3)


def test_a_closed_vocabulary_refuses_other_names(cli):
    f = Formula("F a", props=["a", "b"])
    assert f.progress(["b"]) == f
    with pytest.raises(ValueError, match="unknown proposition `c` \\(known: a, b\\)"):
        f.progress(["c"])
    with pytest.raises(LtlError) as e:
        Formula("F c", props="a,b")
    out = cli.run("ltl", "parse", "F c", "--props", "a,b")
    assert cli_error(out) == str(e.value)


@pytest.mark.parametrize(
    "text, position",
    [
        ("F (a &", (6, 6)),
        ("a $ b", (2, 3)),
        ("F a & G b", (6, 9)),
        ("(a U b", (0, 1)),
        ("!F a", (1, 4)),
        ("a U", (3, 3)),
    ],
)
def test_bad_formulas_raise_ltl_error_with_position_and_caret(cli, text, position):
    with pytest.raises(LtlError) as info:
        Formula(text)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.position == position
    assert e.text == text and e.line is None
    assert str(e).startswith(e.message + "\n  " + text + "\n  ")
    caret = str(e).splitlines()[-1]
    assert caret.strip(" ") == "^" * max(1, position[1] - position[0])
    assert cli_error(cli.run("ltl", "parse", text)) == str(e)
    with pytest.raises(LtlError):
        lpopl.check(text, "a")


def test_a_bad_task_file_names_its_line(tmp_path):
    path = tmp_path / "bad.ltl"
    path.write_text("# tasks\nF a\nG b\n")
    with pytest.raises(LtlError) as info:
        lpopl.task_set(str(path))
    assert info.value.line == 3 and info.value.position == (0, 3)
    assert str(info.value).startswith(f"{path}:3: formula is not co-safe")
    with pytest.raises(FileNotFoundError, match="no such file, and not a built-in task set"):
        lpopl.task_set(str(tmp_path / "missing.ltl"))
    (tmp_path / "empty.ltl").write_text("# nothing\n")
    with pytest.raises(ValueError, match="no tasks"):
        lpopl.task_set(str(tmp_path / "empty.ltl"))


def test_check_with_a_string_trace_and_a_pending_end():
    c = lpopl.check("F (a & F b)", "a;;b")
    assert (c.status, c.step, str(c.formula)) == ("satisfied", 3, "true")
    c = lpopl.check("F (a & F b)", [["a"], ["c"]])
    assert (c.status, c.step, str(c.formula)) == ("pending", None, "F b")
    c = lpopl.check("!a U b", [{"a"}, {"b"}])
    assert (c.status, c.step) == ("falsified", 1)
    assert repr(c) == "Check(status='falsified', step=1, formula=Formula('false'))"
    assert lpopl.check("F a", []).status == "pending"


@pytest.mark.parametrize("name, count", [("sequence", 27), ("interleaving", 34), ("safety", 34)])
def test_subtasks_match_the_cli_in_order(cli, name, count):
    want = cli.json("ltl", "subtasks", name, "--json")
    assert want["count"] == count
    want_texts = [s["formula"] for s in want["subtasks"]]
    for got in (lpopl.subtasks(name), lpopl.subtasks(lpopl.task_set(name))):
        assert len(got) == count
        assert [str(f) for f in got] == want_texts
    tasks = lpopl.task_set(name)
    assert len(tasks) == 10 and len(want["tasks"]) == 10
    # Every task is one of its sub-tasks.
    subs = set(lpopl.subtasks(tasks))
    assert all(t in subs for t in tasks)


def test_subtasks_of_formulas_from_different_stores():
    fs = [Formula("F (a & F b)"), "F (b & F a)"]
    subs = lpopl.subtasks(fs)
    assert set(subs) == {Formula(t) for t in ["F (a & F b)", "F (b & F a)", "F a", "F b"]}


def test_task_sets_and_names():
    assert lpopl.TASK_SETS == ("sequence", "interleaving", "safety")
    assert lpopl.task_names("sequence")[:3] == ["plank", "stick", "cloth"]
    assert str(lpopl.task_set("sequence")[0]) == "F (got_wood & F used_toolshed)"
    assert "is_night" in lpopl.task_set("safety")[0].props


@pytest.mark.skipif(
    not hasattr(lpopl._lpopl, "_panic_for_tests"),
    reason="needs the test-hooks build: "
    'MATURIN_PEP517_ARGS="--features test-hooks" pip install ./python',
)
def test_a_rust_panic_is_a_python_exception_and_the_tables_survive():
    with pytest.raises(BaseException, match="deliberate panic"):
        lpopl._lpopl._panic_for_tests()
    assert Formula("a & b") == Formula("b & a")
