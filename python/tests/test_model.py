"""`lpopl.LPOPL` and the baselines on Gymnasium environments: a small grid defined
here, learned to the optimum; bad inputs; and the craft world through Python
against the native run."""

import csv
from collections import deque
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

import lpopl

# A 4 x 4 grid: the agent starts in the top-left corner.
OBJECTS = {(0, 3): "a", (3, 0): "b", (3, 3): "c", (1, 1): "h", (2, 1): "h"}
MOVES = [(-1, 0), (0, 1), (1, 0), (0, -1)]
TASKS = ["F a", "F (a & F b)", "F (b & F c)", "!h U c", "F (c & F a)"]


class Grid(gymnasium.Env):
    """A deterministic 4 x 4 grid with lettered cells; ``info["labels"]`` holds the
    letter of the agent's cell. Observations: the cell index (``Discrete``) or its
    one-hot vector (``Box``)."""

    def __init__(self, obs="discrete", fail_at=None, label_key="labels"):
        self.action_space = spaces.Discrete(4)
        self.observation_space = (
            spaces.Discrete(16) if obs == "discrete" else spaces.Box(0.0, 1.0, (16,), np.float32)
        )
        self.fail_at = fail_at
        self.label_key = label_key
        self.steps = 0
        self.pos = (0, 0)

    def _obs(self):
        i = self.pos[0] * 4 + self.pos[1]
        if isinstance(self.observation_space, spaces.Discrete):
            return i
        v = np.zeros(16, np.float32)
        v[i] = 1.0
        return v

    def _info(self):
        o = OBJECTS.get(self.pos)
        return {self.label_key: frozenset([o] if o else [])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = (0, 0)
        return self._obs(), self._info()

    def step(self, action):
        self.steps += 1
        if self.fail_at is not None and self.steps >= self.fail_at:
            raise RuntimeError("the grid broke")
        dr, dc = MOVES[int(action)]
        r, c = self.pos[0] + dr, self.pos[1] + dc
        if 0 <= r < 4 and 0 <= c < 4:
            self.pos = (r, c)
        return self._obs(), 0.0, False, False, self._info()


def optimal_steps(task: str):
    """The fewest steps to satisfy ``task`` on the grid, by breadth-first search
    over (cell, progressed formula)."""
    f0 = lpopl.Formula(task).progress(OBJECTS.get((0, 0), ""))
    todo = deque([((0, 0), f0, 0)])
    seen = {((0, 0), f0)}
    while todo:
        pos, f, d = todo.popleft()
        for dr, dc in MOVES:
            r, c = pos[0] + dr, pos[1] + dc
            nxt = (r, c) if 0 <= r < 4 and 0 <= c < 4 else pos
            g = f.progress(OBJECTS.get(nxt, ""))
            if g.is_true:
                return d + 1
            if g.is_false or (nxt, g) in seen:
                continue
            seen.add((nxt, g))
            todo.append((nxt, g, d + 1))
    return None


OPTIMAL = [optimal_steps(t) for t in TASKS]
FAST = {"train": {"test_every": 250, "epsilon": {"steps": 1000}, "curriculum": {"min_steps": 500}}}


def test_the_grid_s_optimal_steps_are_what_a_hand_count_gives():
    # F a: 3 right; F (a & F b): 3 right then 3 down and 3 left; !h U c: 6 avoiding h.
    assert OPTIMAL[0] == 3 and OPTIMAL[1] == 9 and OPTIMAL[3] == 6


def test_tabular_lpopl_learns_every_task_to_the_optimum():
    model = lpopl.LPOPL(Grid(), TASKS, learner="tabular", seed=1, config=FAST, optimal=OPTIMAL)
    model.learn(3000, progress=False)
    last = model.curve[-1]
    assert last["step"] == 3000
    assert last["scores"] == pytest.approx([1.0] * len(TASKS))
    # The greedy policy of a task, followed with progression, reaches its goal.
    env = Grid()
    obs, info = env.reset()
    f = lpopl.Formula(TASKS[1]).progress(info["labels"])
    for _ in range(OPTIMAL[1]):
        obs, _, _, _, info = env.step(model.predict(obs, f, info))
        f = f.progress(info["labels"])
    assert f.is_true


def test_the_same_seed_gives_the_same_curve_and_another_seed_may_not():
    runs = []
    for seed in [4, 4, 5]:
        m = lpopl.LPOPL(Grid(), TASKS, learner="tabular", seed=seed, config=FAST)
        m.learn(1500, progress=False)
        runs.append(m.curve)
    assert runs[0] == runs[1]
    # Another seed explores otherwise: its curve differs somewhere.
    assert runs[0] != runs[2]


class WideGrid(Grid):
    """The grid with Atari's full action set: 18 actions, of which only the last
    four move (up, right, down, left); the others leave the agent where it is."""

    def __init__(self, obs="discrete"):
        super().__init__(obs)
        self.action_space = spaces.Discrete(18)

    def step(self, action):
        a = int(action)
        if a < 14:
            return self._obs(), 0.0, False, False, self._info()
        return super().step(a - 14)


@pytest.mark.parametrize("learner", ["tabular", "dqn"])
def test_eighteen_actions_are_learned_by_lpopl(learner):
    config = {
        **FAST,
        "dqn": {"learning_starts": 200, "bank": {"hidden": [32, 32], "lr": 1e-3}},
    }
    obs = "discrete" if learner == "tabular" else "box"
    model = lpopl.LPOPL(
        WideGrid(obs), TASKS[:2], learner=learner, seed=2, config=config, optimal=OPTIMAL[:2]
    )
    model.learn(4000, progress=False)
    # Only actions 14..17 move: a learner that saw fewer actions could not score.
    assert model.curve[-1]["scores"] == pytest.approx([1.0, 1.0]), model.curve


def test_dqn_lpopl_improves_on_the_grid():
    config = {
        **FAST,
        "dqn": {"learning_starts": 200, "bank": {"hidden": [32, 32], "lr": 1e-3}},
    }
    model = lpopl.LPOPL(Grid("box"), TASKS[:3], seed=3, config=config, optimal=OPTIMAL[:3])
    model.learn(4000, progress=False)
    means = [p["mean"] for p in model.curve]
    assert means[0] < 0.5
    assert max(means[-4:]) > means[0] + 0.4, means


def test_the_baselines_run_on_the_grid_and_hrl_needs_a_state():
    for cls in [lpopl.DQNL, lpopl.HRLE, lpopl.HRLL]:
        m = cls(Grid(), TASKS, learner="tabular", seed=0, config=FAST, optimal=OPTIMAL)
        m.learn(1000, progress=False)
        assert m.curve[-1]["step"] == 1000
    with pytest.raises(ValueError, match="meta-controller needs a state index"):
        lpopl.HRLL(Grid("box"), TASKS)
    # With a state, HRL runs with the DQN learner on a Box observation.
    m = lpopl.HRLL(Grid("box"), TASKS, state=lambda o, i: int(np.argmax(o)), config=FAST)
    m.learn(500, progress=False)


def test_save_and_load_give_the_same_greedy_actions(tmp_path):
    for learner, obs in [("tabular", "discrete"), ("dqn", "box")]:
        model = lpopl.LPOPL(Grid(obs), TASKS, learner=learner, seed=5, config=FAST)
        model.learn(800, progress=False)
        model.save(tmp_path / learner)
        back = lpopl.LPOPL.load(tmp_path / learner, Grid(obs))
        assert back.subtasks == model.subtasks
        env = Grid(obs)
        for cell in range(16):
            env.pos = divmod(cell, 4)
            o, info = env._obs(), env._info()
            for f in model.subtasks:
                assert back.predict(o, f, info) == model.predict(o, f, info), (learner, cell, f)
    assert (tmp_path / "dqn" / "agent.bin").is_file()
    with pytest.raises(ValueError, match="holds a lpopl model, not hrl-e"):
        lpopl.HRLE.load(tmp_path / "tabular", Grid())


def test_a_learn_with_out_writes_a_run_folder_that_resumes(tmp_path):
    cfg = {**FAST, "train": {**FAST["train"], "checkpoint_every": 500}}
    model = lpopl.LPOPL(Grid(), TASKS, learner="tabular", seed=2, config=cfg, optimal=OPTIMAL)
    model.learn(2000, out=tmp_path / "run", progress=False)
    run = lpopl.load_run(tmp_path / "run")
    assert run.done and run.summary["steps"] == 2000
    assert run.config["tasks"] == TASKS
    assert list(run.curve["step"]) == [250 * i for i in range(1, 9)]
    assert [p["step"] for p in model.curve] == list(run.curve["step"])
    # Done already: nothing runs again; other settings are refused.
    model.learn(2000, out=tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="other settings"):
        model.learn(3000, out=tmp_path / "run", progress=False)


def test_a_callback_sees_every_test_point_and_may_stop():
    seen = []

    def cb(point):
        seen.append(point["step"])
        return point["step"] < 500

    model = lpopl.LPOPL(Grid(), TASKS, learner="tabular", config=FAST)
    model.learn(3000, callback=cb, progress=False)
    assert seen == [250, 500]


def test_bad_inputs_raise_named_exceptions(tmp_path):
    class Continuous(Grid):
        def __init__(self):
            super().__init__()
            self.action_space = spaces.Box(-1, 1, (2,))

    with pytest.raises(ValueError, match="takes Discrete actions; use learner='sac'"):
        lpopl.LPOPL(Continuous(), TASKS, learner="dqn")
    with pytest.raises(ValueError, match="the sac learner takes a Box"):
        lpopl.LPOPL(Grid(), TASKS, learner="sac")

    class Texty(Grid):
        def __init__(self):
            super().__init__()
            self.observation_space = spaces.Sequence(spaces.Discrete(3))

    with pytest.raises(ValueError, match="cannot be flattened"):
        lpopl.LPOPL(Texty(), TASKS)
    with pytest.raises(ValueError, match="needs a state index"):
        lpopl.LPOPL(Grid("box"), TASKS, learner="tabular")
    with pytest.raises(lpopl.LtlError):
        lpopl.LPOPL(Grid(), ["F (a &"])
    with pytest.raises(lpopl.LtlError, match="not co-safe|co-safe"):
        lpopl.LPOPL(Grid(), ["G a"])
    with pytest.raises(ValueError, match="unknown field"):
        lpopl.LPOPL(Grid(), TASKS, config={"dqn": {"bank": {"lrr": 1}}})

    # The state callable returning a non-integer: an EnvError caused by TypeError.
    m = lpopl.LPOPL(Grid(), TASKS, learner="tabular", state=lambda o, i: "cell", config=FAST)
    with pytest.raises(lpopl.EnvError) as e:
        m.learn(100, progress=False)
    assert isinstance(e.value.__cause__, TypeError) and "not an int" in str(e.value)
    # Labels: a name no task mentions is ignored, unless strict.
    grid = Grid(label_key="x")
    labels = lambda o, i: {"zzz"} | set(i["x"])  # noqa: E731
    lpopl.LPOPL(grid, TASKS, labels=labels, learner="tabular", config=FAST).learn(300, progress=False)
    m = lpopl.LPOPL(grid, TASKS, labels=labels, learner="tabular", config=FAST, strict=True)
    with pytest.raises(lpopl.EnvError, match="'zzz' names no proposition"):
        m.learn(300, progress=False)
    with pytest.raises(lpopl.EnvError, match="no 'labels'"):
        lpopl.LPOPL(grid, TASKS, learner="tabular").learn(300, progress=False)
    # predict: a formula without a Q-function (without composition).
    m = lpopl.LPOPL(Grid(), TASKS, learner="tabular")
    with pytest.raises(KeyError, match=r"F \(b & F a\) \| F h` is not a task or sub-task"):
        m.predict(0, "F (b & F a) | F h", compose=False)
    # With it (the default), composition needs the labels.
    with pytest.raises(ValueError, match="pass info"):
        m.predict(0, "F (b & F a) | F h")
    assert m.predict(0, "F a") in range(4)


def test_an_exception_in_the_environment_keeps_the_run_folder(tmp_path):
    cfg = {**FAST, "train": {**FAST["train"], "checkpoint_every": 500}}
    model = lpopl.LPOPL(Grid(fail_at=1200), TASKS, learner="tabular", config=cfg)
    with pytest.raises(lpopl.EnvError, match="step") as e:
        model.learn(2000, out=tmp_path / "run", progress=False)
    assert isinstance(e.value.__cause__, RuntimeError)
    assert "the grid broke" in str(e.value.__cause__)
    run = lpopl.load_run(tmp_path / "run")
    assert not run.done and list(run.curve["step"])[-1] < 1200
    assert (tmp_path / "run" / "checkpoint.bin").is_file()
    # A sound environment resumes the run from its checkpoint and finishes it.
    model = lpopl.LPOPL(Grid(), TASKS, learner="tabular", config=cfg)
    model.learn(2000, out=tmp_path / "run", progress=False)
    run = lpopl.load_run(tmp_path / "run")
    assert run.done and list(run.curve["step"]) == [250 * i for i in range(1, 9)]


def numeric_rows(path: Path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return [[float(x) for x in r] for r in rows[1:]]


def test_the_craft_world_through_python_gives_the_native_curve(cli, tmp_path):
    steps = "3000"
    cli.ok(
        "train", "--learner", "tabular", "--tasks", "sequence", "--map", "0",
        "--steps", steps, "--seed", "3", "--quiet", "--out", str(tmp_path / "native"),
    )
    tasks = [str(f) for f in lpopl.task_set("sequence")]
    optimal = lpopl.optimal_steps(0, "sequence")
    model = lpopl.LPOPL(
        lpopl.CraftEnv(map=0, task=None, tasks="sequence"),
        tasks,
        learner="tabular",
        seed=3,
        state=lambda obs, info: info["state"],
        optimal=optimal,
    )
    model.learn(int(steps), out=tmp_path / "py", progress=False)
    native = numeric_rows(tmp_path / "native" / "curve.csv")
    py = numeric_rows(tmp_path / "py" / "curve.csv")
    assert len(native) == 30 and py == native


def test_a_warm_start_and_tasks_that_arrive_work_on_a_python_environment(tmp_path, capfd):
    old = lpopl.LPOPL(Grid(), TASKS[:2], learner="tabular", seed=1, config=FAST, optimal=OPTIMAL[:2])
    old.learn(3000, out=tmp_path / "old", save=True, progress=False)
    assert old.curve[-1]["scores"] == pytest.approx([1.0, 1.0])
    capfd.readouterr()
    # A warm start: the two learned tasks' sub-tasks keep their Q-functions, so the
    # first test already scores them at the optimum; a fresh model does not.
    config = {**FAST, "init_from": str(tmp_path / "old")}
    warm = lpopl.LPOPL(Grid(), TASKS[:3], learner="tabular", seed=1, config=config, optimal=OPTIMAL[:3])
    warm.learn(250, out=tmp_path / "warm", progress=False)
    assert "warm start from" in capfd.readouterr().err
    fresh = lpopl.LPOPL(Grid(), TASKS[:3], learner="tabular", seed=1, config=FAST, optimal=OPTIMAL[:3])
    fresh.learn(250, progress=False)
    assert warm.curve[0]["scores"][:2] == pytest.approx([1.0, 1.0])
    assert fresh.curve[0]["scores"][1] < 1.0
    # A task that arrives at step 1 000: its column is empty before, scored after.
    config = {**FAST, "train": {**FAST["train"], "arrivals": [{"step": 1000, "tasks": [TASKS[2]]}]}}
    grown = lpopl.LPOPL(Grid(), TASKS[:2], learner="tabular", seed=1, config=config, optimal=OPTIMAL[:3])
    grown.learn(3000, out=tmp_path / "grown", progress=False)
    run = lpopl.load_run(tmp_path / "grown")
    assert run.done
    assert [len(p["scores"]) for p in grown.curve] == [2] * 4 + [3] * 8
    assert grown.curve[-1]["scores"] == pytest.approx([1.0, 1.0, 1.0])
