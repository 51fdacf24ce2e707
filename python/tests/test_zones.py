"""lpopl.ZonesEnv: the continuous zones world as a Gymnasium environment."""

import copy
import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lpopl
from lpopl import Formula, ZonesEnv


def checked(**kwargs):
    """`check_env` on the registered environment, every warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make("lpopl/Zones-v0", disable_env_checker=True, **kwargs)
        check_env(env.unwrapped)
        env.close()


def test_check_env_passes_without_warnings():
    checked(layout=0, task=0, tasks="zones-sequence")
    checked(layout="random:7", task=2, tasks="zones-avoidance", render_mode="ansi")


def test_spaces_and_observation():
    env = ZonesEnv(layout=1, task="F red")
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    n = len(env.zones)
    assert n == 8 and env.observation_space.shape == (4 + 2 * n,)
    obs, info = env.reset(seed=0)
    x, y = env.start
    assert obs.dtype == np.float32
    assert obs[:4].tolist() == pytest.approx([x, y, 0.0, 0.0])
    for i, (_, cx, cy, _) in enumerate(env.zones):
        assert obs[4 + 2 * i : 6 + 2 * i].tolist() == pytest.approx([cx - x, cy - y])
    assert info["labels"] == frozenset()
    assert env.observation_space.contains(obs)
    assert env.propositions == ["red", "green", "blue", "yellow"]


def drive_to(env, colour, limit=200):
    """Heads at full speed to the nearest zone of `colour`; returns the last step."""
    x, y = env.position
    _, cx, cy, _ = min(
        (z for z in env.zones if z[0] == colour),
        key=lambda z: math.hypot(z[1] - x, z[2] - y) - z[3],
    )
    for _ in range(limit):
        x, y = env.position
        d = math.hypot(cx - x, cy - y)
        out = env.step(np.array([(cx - x) / d, (cy - y) / d], dtype=np.float32))
        if colour in out[4]["labels"] or out[2]:
            return out
    raise AssertionError(f"never reached {colour}")


def test_reaching_the_zones_in_order_gives_the_reward():
    env = ZonesEnv(layout=0, task="F (red & F green)")
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = drive_to(env, "red")
    assert info["labels"] == frozenset({"red"}) and reward == 0.0 and not terminated
    assert info["formula"] == Formula("F green")
    obs, reward, terminated, truncated, info = drive_to(env, "green")
    assert reward == 1.0 and terminated and not truncated
    assert info["formula"] == Formula("true")


def test_avoidance_is_falsified_by_the_forbidden_colour():
    # Layout 1: a blue zone lies on the straight way from the start to a red one.
    env = ZonesEnv(layout=1, task="!blue U red")
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = drive_to(env, "blue")
    assert terminated and reward == 0.0
    assert info["formula"] == Formula("false")


def test_the_same_actions_give_the_same_episode_whatever_the_seed():
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(60, 2)).astype(np.float32)
    runs = []
    for seed in (0, 0, 5):
        env = ZonesEnv(layout="random:3", task=None)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for a in actions:
            trace.append(env.step(a)[0])
        runs.append(np.stack(trace))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])


def test_deepcopy_is_independent():
    env = ZonesEnv(layout=2, task=None)
    env.reset(seed=0)
    env.step([1.0, 0.0])
    other = copy.deepcopy(env)
    other.step([0.0, -1.0])
    assert env.position != other.position
    env.step([0.0, -1.0])
    assert env.position == other.position


def test_bad_actions_are_clear_errors():
    env = ZonesEnv(layout=0, task=0)
    env.reset(seed=0)
    before = env.position
    with pytest.raises(ValueError, match="action component 0 is NaN: a zones action must be finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="component 1 is inf"):
        env.step([0.0, math.inf])
    with pytest.raises(ValueError, match="has 2 components .* not 3"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError, match="a zones action is an array of 2 floats"):
        env.step("up")
    assert env.position == before
    # Beyond the box: clamped, then scaled to length 1 (documented).
    env.step(np.array([7.0, 0.0], dtype=np.float32))
    assert env.velocity[0] == pytest.approx(0.075) and env.velocity[1] == 0.0


def test_bad_layouts_and_tasks(tmp_path):
    bad = tmp_path / "bad.zones"
    bad.write_text("start 0 0\nzone purple 0 0 0.2\n")
    with pytest.raises(lpopl.MapError, match=r"bad.zones:2: unknown colour `purple`"):
        ZonesEnv(layout=str(bad))
    with pytest.raises(FileNotFoundError, match="cannot read layout file"):
        ZonesEnv(layout=str(tmp_path / "missing.zones"))
    with pytest.raises(lpopl.MapError, match="after `random:` comes a seed"):
        ZonesEnv(layout="random:x")
    with pytest.raises(lpopl.LtlError):
        ZonesEnv(task="F got_wood")
    with pytest.raises(IndexError):
        ZonesEnv(task=10)
    with pytest.raises(ValueError, match="render_mode"):
        ZonesEnv(render_mode="human")


def test_a_layout_file_and_render(tmp_path):
    f = tmp_path / "mine.zones"
    f.write_text("# two zones\nstart -0.5 0\nzone red 0.5 0 0.3\nzone y 0 0.6 0.2\n")
    env = ZonesEnv(layout=f, task="F red", render_mode="ansi", max_episode_steps=3)
    assert env.zones == [("red", 0.5, 0.0, 0.3), ("yellow", 0.0, 0.6, 0.2)]
    env.reset(seed=0)
    text = env.render()
    assert "A" in text and "r" in text and "y" in text
    for _ in range(2):
        assert not env.step([1.0, 0.0])[3]
    assert env.step([1.0, 0.0])[3]
    assert ZonesEnv(layout=0).layout_text.startswith("start 0.0 0.0\n")
