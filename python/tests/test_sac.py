"""LPOPL-SAC and SAC-L on a Gymnasium environment with a Box action space: learn,
predict, save, load, run folders, resume, and the bad inputs of continuous actions."""

import numpy as np
import pytest
import gymnasium
from gymnasium import spaces

import lpopl

# Two discs on the unit square: `a` on the left, `b` on the right; the point starts
# between them and moves by at most 0.1 per axis a step.
DISCS = {"a": (0.15, 0.5), "b": (0.85, 0.5)}
RADIUS = 0.1
TASKS = ["F a", "F b"]
# The fewest steps to either disc: 0.25 at 0.1 a step.
OPTIMAL = [3, 3]
CONFIG = {
    "train": {"test_every": 500, "test_steps": 30, "checkpoint_every": 1000},
    "sac": {"hidden": [32, 32], "batch": 32, "lr": 1e-3, "learning_starts": 200, "threads": 1},
}


class Point(gymnasium.Env):
    """The point world; ``info["labels"]`` holds the discs the point is in.
    ``nan_at``: the observation of that step is NaN (a broken user environment)."""

    metadata = {"render_modes": []}

    def __init__(self, high=1.0, nan_at=None, action_space=None):
        self.action_space = action_space or spaces.Box(-1.0, high, (2,), np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, (2,), np.float32)
        self.nan_at = nan_at
        self.steps = 0
        self.t = 0
        self.pos = np.array([0.5, 0.5])

    def _info(self):
        inside = [n for n, c in DISCS.items() if np.hypot(*(self.pos - c)) <= RADIUS]
        return {"labels": inside}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = np.array([0.5, 0.5])
        self.t = 0
        return self.pos.astype(np.float32), self._info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        assert a.shape == (2,) and np.all(np.abs(a) <= 1.0 + 1e-6), a
        self.pos = np.clip(self.pos + 0.1 * a, 0.0, 1.0)
        self.steps += 1
        self.t += 1
        obs = self.pos.astype(np.float32)
        if self.nan_at is not None and self.steps >= self.nan_at:
            obs = np.full(2, np.nan, np.float32)
        return obs, 0.0, False, self.t >= 40, self._info()


def test_lpopl_sac_learns_each_task_and_predicts_actions_in_the_box():
    model = lpopl.LPOPL(Point(), TASKS, seed=0, config=CONFIG, optimal=OPTIMAL)
    assert 'learner = "sac"' in model.config and set(model.subtasks) == {"F a", "F b"}
    model.learn(6000, progress=False)
    last = model.curve[-1]["scores"]
    # Each task within two steps of the fewest (gamma^2 of the reference's value).
    assert min(last) >= 0.81 - 1e-9, model.curve
    obs, _ = Point().reset()
    act = model.predict(obs, "F a")
    assert isinstance(act, np.ndarray) and act.shape == (2,) and act.dtype == np.float32
    assert np.all(np.abs(act) <= 1.0) and act[0] < 0  # towards `a`, on the left
    assert model.predict(obs, "F b")[0] > 0


def test_sacl_runs_and_a_saved_model_predicts_the_same(tmp_path):
    model = lpopl.SACL(Point(), TASKS, config=CONFIG, optimal=OPTIMAL)
    assert model._core.algo == "dqn-l" and model._core.learner == "sac"
    model.learn(1500, progress=False)
    model.save(tmp_path / "m")
    back = lpopl.SACL.load(tmp_path / "m", Point())
    for x in (0.3, 0.5, 0.7):
        obs = np.array([x, 0.5], np.float32)
        for f in TASKS:
            assert np.array_equal(model.predict(obs, f), back.predict(obs, f))


def test_a_run_folder_resumes_and_finishes(tmp_path):
    def stop_at_1000(point):
        return point["step"] < 1000

    model = lpopl.LPOPL(Point(), TASKS, config=CONFIG, optimal=OPTIMAL)
    model.learn(2000, out=tmp_path / "run", callback=stop_at_1000, progress=False)
    run = lpopl.load_run(tmp_path / "run")
    assert not run.done and (tmp_path / "run" / "checkpoint.bin").is_file()
    model = lpopl.LPOPL(Point(), TASKS, config=CONFIG, optimal=OPTIMAL)
    model.learn(2000, out=tmp_path / "run", progress=False)
    run = lpopl.load_run(tmp_path / "run")
    assert run.done and list(run.curve["step"]) == [500, 1000, 1500, 2000]
    assert run.config["learner"] == "sac"


def test_bad_continuous_inputs_are_clear_errors_and_keep_the_run_folder(tmp_path):
    with pytest.raises(ValueError, match="infinite bounds"):
        lpopl.LPOPL(Point(high=np.inf), TASKS)
    dict_space = spaces.Dict({"v": spaces.Box(-1.0, 1.0, (2,), np.float32)})
    with pytest.raises(TypeError, match="Discrete action space .* or a Box"):
        lpopl.LPOPL(Point(action_space=dict_space), TASKS)
    with pytest.raises(ValueError, match="use learner='sac'"):
        lpopl.LPOPL(Point(), TASKS, learner="dqn")
    # NaN observations from the user's environment: an error that says so, and the
    # run folder keeps what was written before.
    cfg = {**CONFIG, "train": {**CONFIG["train"], "test_every": 250, "checkpoint_every": 500}}
    model = lpopl.LPOPL(Point(nan_at=1200), TASKS, config=cfg)
    with pytest.raises(ValueError, match="NaN at feature 0 of 2"):
        model.learn(2000, out=tmp_path / "run", progress=False)
    run = lpopl.load_run(tmp_path / "run")
    assert not run.done and 0 < list(run.curve["step"])[-1] < 1200
    assert (tmp_path / "run" / "checkpoint.bin").is_file()
    assert (tmp_path / "run" / "config.toml").is_file()


def test_lpopl_sac_runs_on_zones_env():
    env = lpopl.ZonesEnv(layout=1, task=None)
    small = {"train": {"test_every": 200, "test_steps": 50},
             "sac": {"hidden": [16], "batch": 16, "learning_starts": 100, "threads": 1}}
    model = lpopl.LPOPL(env, ["F (red & F green)", "F blue"], config=small)
    model.learn(400, progress=False)
    assert [p["step"] for p in model.curve] == [200, 400]
    obs, _ = env.reset()
    act = model.predict(obs, "F blue")
    assert env.action_space.contains(act)
