"""`lpopl.train`: the CLI's runs from Python, bit for bit, with settings as dicts."""

import os
import signal
import threading
from pathlib import Path

import pytest

import lpopl

TABULAR = dict(learner="tabular", steps=3000, seed=2, progress=False)


def read(folder: Path, name: str) -> bytes:
    return (folder / name).read_bytes()


def test_a_tabular_run_writes_the_same_files_as_the_cli(cli, tmp_path):
    run = lpopl.train(**TABULAR, tasks="interleaving", map=5, out=tmp_path / "py")
    cli.ok(
        "train", "--learner", "tabular", "--steps", "3000", "--seed", "2",
        "--tasks", "interleaving", "--map", "5", "--quiet", "--out", str(tmp_path / "cli"),
    )
    for name in ["curve.csv", "config.toml"]:
        assert read(tmp_path / "py", name) == read(tmp_path / "cli", name), name
    assert run.done and run.summary["steps"] == 3000
    assert run.config["train"]["seed"] == 2
    assert run.curve["step"][-1] == 3000


def test_settings_come_as_a_dict_a_file_a_preset_or_set_strings(tmp_path):
    settings = tmp_path / "settings.toml"
    settings.write_text("[tabular]\nalpha = 0.5\n\n[train]\ntest_every = 500\n")
    run = lpopl.train(
        **TABULAR,
        config=settings,
        set=["tabular.init=1"],
        preset="public-code",
        out=tmp_path / "a",
    )
    assert run.config["tabular"] == {"alpha": 0.5, "init": 1.0}
    assert run.config["train"]["test_every"] == 500
    assert run.config["dqn"]["bank"]["hidden"] == [64, 64, 64]
    assert len(run.curve["step"]) == 6
    run = lpopl.train(
        **TABULAR, config={"tabular": {"alpha": 0.25}, "train": {"test_every": 1000}},
        out=tmp_path / "b",
    )
    assert run.config["tabular"]["alpha"] == 0.25
    assert list(run.curve["step"]) == [1000, 2000, 3000]


def test_bad_settings_are_errors_that_name_them(tmp_path):
    with pytest.raises(TypeError, match="unexpected option `stepz`"):
        lpopl.train(stepz=3, out=tmp_path / "x")
    with pytest.raises(ValueError, match=r"dqn\.bank\.lrr`: unknown field"):
        lpopl.train(config={"dqn": {"bank": {"lrr": 1}}}, out=tmp_path / "x")
    with pytest.raises(ValueError, match="train.steps"):
        lpopl.train(steps="many", out=tmp_path / "x")
    with pytest.raises(FileNotFoundError, match=r"cannot read .*nope\.toml: No such file"):
        lpopl.train(config=tmp_path / "nope.toml", out=tmp_path / "x")
    with pytest.raises(ValueError, match="not one of `paper`"):
        lpopl.train(preset="tf", out=tmp_path / "x")
    with pytest.raises(ValueError, match="built-in maps are 0-9"):
        lpopl.train(**TABULAR, map=11, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_a_finished_run_is_kept(tmp_path):
    lpopl.train(**TABULAR, out=tmp_path / "r")
    curve = read(tmp_path / "r", "curve.csv")
    with pytest.raises(ValueError, match=r"train\.steps: 3000 → 4000"):
        lpopl.train(**{**TABULAR, "steps": 4000}, out=tmp_path / "r")
    assert read(tmp_path / "r", "curve.csv") == curve
    run = lpopl.train(**TABULAR, out=tmp_path / "r")  # done already: kept as it is
    assert run.done and read(tmp_path / "r", "curve.csv") == curve


def test_ctrl_c_keeps_a_checkpoint_and_the_same_call_resumes(tmp_path):
    long = dict(learner="tabular", steps=3_000_000, test_every=10_000, progress=False)
    curve = tmp_path / "cut" / "curve.csv"

    def interrupt_mid_run():
        # Once a few test rows are written, the run is surely under way.
        while not curve.exists() or curve.read_text().count("\n") < 4:
            threading.Event().wait(0.01)
        os.kill(os.getpid(), signal.SIGINT)

    # Python's own Ctrl-C handler, even where the parent process ignores SIGINT
    # (as a shell does for its background jobs).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt_mid_run, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            lpopl.train(**long, out=tmp_path / "cut")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert (tmp_path / "cut" / "checkpoint.bin").exists()
    assert not (tmp_path / "cut" / "summary.json").exists()
    lpopl.train(**long, out=tmp_path / "cut")
    lpopl.train(**long, out=tmp_path / "whole")
    assert read(tmp_path / "cut", "curve.csv") == read(tmp_path / "whole", "curve.csv")


def test_a_run_from_an_automaton_is_the_cli_run(cli, tmp_path):
    hoa = tmp_path / "patrol.hoa"
    formula = "G F got_wood & G F used_toolshed"
    hoa.write_text(cli.ok("ltl", "automaton", formula, "--semantics", "ltl", "--hoa"))
    run = lpopl.train(
        **TABULAR, semantics="ltl", automaton=str(hoa), test_every=1000, out=tmp_path / "py"
    )
    cli.ok(
        "train", "--learner", "tabular", "--steps", "3000", "--seed", "2",
        "--semantics", "ltl", "--automaton", str(hoa), "--test-every", "1000",
        "--quiet", "--out", str(tmp_path / "cli"),
    )
    for name in ["curve.csv", "config.toml"]:
        assert read(tmp_path / "py", name) == read(tmp_path / "cli", name), name
    assert run.config["tasks"] == []
    assert run.config["automata"][0]["name"] == formula
    assert run.config["automata"][0]["hoa"] == hoa.read_text()
    with pytest.raises(ValueError, match="not an HOA file"):
        lpopl.train(**TABULAR, semantics="ltl", automaton=__file__, out=tmp_path / "bad")
