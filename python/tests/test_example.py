"""The MiniGrid example (examples/minigrid_tasks.py): its labelling function agrees
with the room's own state, its optimal steps are what the room allows, and a short
run of each of its learners goes through."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("minigrid")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))

import minigrid_tasks as ex  # noqa: E402

import lpopl  # noqa: E402


def test_the_labels_read_from_the_grid_are_the_room_s():
    env = ex.make_env()
    obs, info = env.reset(seed=0)
    room = env.unwrapped
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        assert ex.labels(obs, info) == ex.labels_of(room)
        x, y, d = ex.agent_of(obs)
        assert (x, y, d) == (*room.agent_pos, room.agent_dir)
        seen |= ex.labels(obs, info)
        obs, _, terminated, truncated, info = env.step(int(rng.integers(3)))
        if terminated or truncated:
            obs, info = env.reset()
    assert {"hazard", "key"} <= seen


def test_the_optimal_steps_are_those_of_the_room():
    # Facing the key: four steps forward along the top row (over the red floor);
    # without the red floor, around the band's lower end.
    steps = dict(zip(ex.FORMULAS, [ex.optimal_steps(t) for t in ex.FORMULAS]))
    assert steps["F key"] == 4
    assert steps["!hazard U key"] > steps["F key"]
    assert all(s is not None for s in steps.values())


def test_both_learners_run_on_the_room(tmp_path):
    for cls in [lpopl.LPOPL, lpopl.HRLL]:
        m = cls(ex.make_env(), ex.TASKS, labels=ex.labels, state=ex.state,
                config={"dqn": {"feature_divisor": 10.0}, "train": {"test_every": 250}})
        m.learn(500, out=tmp_path / cls.__name__, progress=False)
        run = lpopl.load_run(tmp_path / cls.__name__)
        assert run.done
        # A test every 250 steps, a score in [0, 1] per task, the same in the folder.
        assert [p["step"] for p in m.curve] == [250, 500] == list(run.curve["step"])
        for p in m.curve:
            assert len(p["scores"]) == len(ex.TASKS)
            assert all(0.0 <= x <= 1.0 for x in p["scores"]), m.curve
