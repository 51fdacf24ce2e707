"""lpopl.ZonesEnv with a new layout at every episode, and the observation setting."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from lpopl import ZonesEnv


def checked(**kwargs):
    """`check_env` on the registered environment, every warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make("lpopl/Zones-v0", disable_env_checker=True, **kwargs)
        check_env(env.unwrapped)
        env.close()


def test_check_env_passes_with_random_layouts():
    checked(layout="random", task=0, tasks="zones-sequence")
    checked(layout="random", task=2, tasks="zones-avoidance", observation="lidar")
    checked(layout="field:3", observation="sorted", render_mode="ansi")


def test_a_seed_reproduces_its_layout_and_its_episode():
    def episode(seed):
        env = ZonesEnv(layout="random", task="F (red & F blue)")
        obs, _ = env.reset(seed=seed)
        layout = env.layout_text
        trace = [obs]
        rng = np.random.default_rng(0)
        for _ in range(30):
            out = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            trace.append(out[0])
        return layout, np.stack(trace)

    a, b, c = episode(3), episode(3), episode(4)
    assert a[0] == b[0] and np.array_equal(a[1], b[1])
    assert a[0] != c[0]
    env = ZonesEnv(layout="random")
    assert not env.fixed_layout and env.observation == "lidar"
    env.reset(seed=5)
    first = env.layout_text
    env.reset()
    assert env.layout_text != first, "a new layout at every reset"


def test_random_layouts_hold_two_zones_of_each_colour_and_fixed_bounds():
    env = ZonesEnv(layout="random", task=None, observation="sorted")
    assert env.observation_space.shape == (20,)
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        colours = sorted(z[0] for z in env.zones)
        assert colours == sorted(["red", "green", "blue", "yellow"] * 2)
        assert all(abs(z[1]) <= 2.5 / 3.3 and abs(z[2]) <= 2.5 / 3.3 for z in env.zones)
        assert env.observation_space.contains(obs)
        # Sorted: each colour's zones nearest first, in proposition order.
        x, y = env.position
        for i, colour in enumerate(env.propositions):
            want = sorted(
                ((cx - x, cy - y) for c, cx, cy, _ in env.zones if c == colour),
                key=lambda d: d[0] ** 2 + d[1] ** 2,
            )
            got = obs[4 + 4 * i : 8 + 4 * i].tolist()
            assert got == pytest.approx([v for pair in want for v in pair])
    lidar = ZonesEnv(layout="random")
    assert lidar.observation == "lidar" and lidar.observation_space.shape == (68,)


def test_the_default_observation_of_a_fixed_layout_is_unchanged():
    a = ZonesEnv(layout=1)
    b = ZonesEnv(layout=1, observation="layout")
    assert a.observation == "layout" and a.fixed_layout
    assert np.array_equal(a.reset(seed=0)[0], b.reset(seed=0)[0])
    assert a.observation_space == b.observation_space


def test_bad_observations_are_refused():
    with pytest.raises(ValueError, match='use "sorted" or "lidar"'):
        ZonesEnv(layout="random", observation="layout")
    with pytest.raises(ValueError, match="is not one of"):
        ZonesEnv(observation="radar")
