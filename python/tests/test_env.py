"""The craft world as a Gymnasium environment."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lpopl
from lpopl import CraftEnv, Formula


def checked(**kwargs):
    """`check_env` on the registered environment, every warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make("lpopl/Craft-v0", disable_env_checker=True, **kwargs)
        check_env(env.unwrapped)
        env.close()


def test_check_env_passes_without_warnings_on_a_plain_task():
    checked(map=0, task=0, tasks="sequence")


def test_check_env_passes_without_warnings_on_a_safety_task_with_the_clock():
    checked(map=3, task=4, tasks="safety")
    env = CraftEnv(map=3, task=4, tasks="safety")
    assert env.clock and env.observation_space.shape == (len(env.objects) + 1,)


def test_check_env_passes_with_slip_and_rendering():
    checked(map=5, task="F (a & F b)", slip=0.2, render_mode="ansi")
    checked(map=5, task="F (a & F b)", slip=0.2, render_mode="rgb_array")


def test_make_adds_the_papers_step_limit():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Two objects on one cell: never satisfied, so only the limit ends it.
        env = gymnasium.make("lpopl/Craft-v0", task="F (got_wood & used_toolshed)")
        assert env.spec.max_episode_steps == 100
        assert env.unwrapped.max_episode_steps is None
        env.reset(seed=0)
        env.action_space.seed(0)
        for t in range(1, 101):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            assert not terminated and truncated == (t == 100)


def features(env):
    """The features by their definition (the paper's), from the map and position."""
    r, c = env.position
    out = [abs(r - orow) + abs(c - ocol) for orow, ocol, _ in env.objects]
    if env.clock:
        hour = env.hour
        out.append(1 + 21 - hour if 4 <= hour <= 21 else 0)
    return np.array(out, dtype=np.float32)


def test_observations_are_the_features_within_their_bounds():
    rng = np.random.default_rng(0)
    for kwargs in [dict(map=0), dict(map=7, tasks="safety", task=9), dict(map=2, clock=True)]:
        env = CraftEnv(**kwargs)
        obs, info = env.reset(seed=1)
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        assert np.array_equal(obs, features(env))
        for _ in range(300):
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(4)))
            assert obs in env.observation_space
            assert np.array_equal(obs, features(env))
            if terminated or truncated:
                obs, info = env.reset()
    # The bounds are exact: every distance 0 is reached on the object's cell.
    env = CraftEnv(map=0)
    assert np.all(env.observation_space.low == 0)
    assert env.observation_space.high.max() <= 19 + 19


def test_clock_feature_and_is_night():
    env = CraftEnv(map=0, clock=True)
    obs, info = env.reset(seed=0)
    assert env.hour == 12 and obs[-1] == 10
    nights = []
    for _ in range(24):
        obs, _, _, _, info = env.step(0)
        nights.append("is_night" in info["labels"])
    # Night is hour < 5 or hour > 21: hours 22..4 after starting at 12.
    assert nights == [h < 5 or h > 21 for h in [(12 + k) % 24 for k in range(1, 25)]]
    assert env.observation_space.high[-1] == 18 and env.observation_space.low[-1] == 0
    assert not CraftEnv(map=0).clock
    assert CraftEnv(map=0, tasks="safety").clock
    assert not CraftEnv(map=0, tasks="safety", clock=False).clock


def test_reward_termination_and_the_progressed_formula():
    env = CraftEnv(map=0, task="F (got_wood & F used_toolshed)")
    obs, info = env.reset(seed=0)
    assert info["formula"] == env.task == lpopl.task_set("sequence")[0]
    rng = np.random.default_rng(3)
    total, formula = 0.0, info["formula"]
    for t in range(100_000):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(4)))
        assert info["formula"] == formula.progress(info["labels"])
        formula = info["formula"]
        total += reward
        assert reward == (1.0 if terminated and formula.is_true else 0.0)
        if terminated:
            break
    assert terminated and not truncated and total == 1.0 and formula.is_true


def test_info_labels_are_the_propositions_of_the_cell():
    env = CraftEnv(map=0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(1)  # right, onto a shelter cell
    assert info["labels"] == frozenset({"at_shelter"}) == env.labels
    assert env.position == (10, 11)


def test_the_initial_label_is_progressed_at_reset():
    env = CraftEnv(map=0, task="X used_toolshed")
    _, info = env.reset(seed=0)
    assert info["formula"] == Formula("used_toolshed")
    env = CraftEnv(map=0, task="!got_wood")
    _, info = env.reset(seed=0)
    assert info["formula"].is_true
    _, reward, terminated, _, _ = env.step(0)
    assert reward == 0.0 and terminated
    # With the clock on and a night-only task, reset is at day: not yet false.
    env = CraftEnv(map=0, task="!is_night U got_wood")
    _, info = env.reset(seed=0)
    assert str(info["formula"]) == "!is_night U got_wood"


def test_a_safety_task_is_falsified_outside_the_shelter_at_night():
    env = CraftEnv(map=0, task=0, tasks="safety")
    env.reset(seed=0)
    for t in range(1, 30):
        _, reward, terminated, truncated, info = env.step(0)  # up, away from shelters
        if terminated:
            break
    assert terminated and info["formula"].is_false and reward == 0.0
    assert env.hour == 22 and "is_night" in info["labels"]


def test_truncation_at_the_step_limit():
    env = CraftEnv(map=0, task="F used_axe", max_episode_steps=3)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.reset(seed=0)
    assert env.elapsed_steps == 0
    with pytest.raises(ValueError, match="positive"):
        CraftEnv(max_episode_steps=0)


def test_reset_with_a_seed_is_reproducible():
    def trajectory(seed):
        env = CraftEnv(map=4, slip=0.3)
        env.reset(seed=seed)
        env.action_space.seed(7)
        positions = []
        for _ in range(200):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            positions.append(env.position)
            if terminated or truncated:
                env.reset()
        return positions

    assert trajectory(5) == trajectory(5)
    assert trajectory(5) != trajectory(6)
    env = CraftEnv(map=4, slip=0.3)
    first = [env.reset(seed=9)[0]] + [env.reset()[0] for _ in range(2)]
    second = [env.reset(seed=9)[0]] + [env.reset()[0] for _ in range(2)]
    assert all(np.array_equal(a, b) for a, b in zip(first, second))


def test_without_slip_the_world_is_deterministic():
    env = CraftEnv(map=0)
    env.reset(seed=0)
    positions = []
    for action in (0, 1, 2, 3):  # up, right, down, left
        env.step(action)
        positions.append(env.position)
    assert positions == [(9, 10), (9, 11), (10, 11), (10, 10)]
    assert lpopl.ACTIONS == ("up", "right", "down", "left")


def test_render_ansi_is_map_show(cli):
    env = CraftEnv(map=6, render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == cli.ok("map", "show", "6")
    env.step(0)
    frame = env.render().splitlines()
    r, c = env.position
    assert frame[r][c] == "A" and frame[r + 1][c] != "A"
    assert CraftEnv(map=6).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        CraftEnv(render_mode="human")


def cell(frame, r, c):
    """The colour at the centre of cell (r, c) of an rgb_array frame."""
    k = lpopl.env.CELL_PIXELS
    return tuple(int(v) for v in frame[r * k + k // 2, c * k + k // 2])


def test_render_rgb_array_draws_the_map_the_agent_and_the_night():
    from lpopl.env import AGENT_COLOUR, CELL_PIXELS, COLOURS

    # No task of its own, so the episode runs into the night without ending.
    env = CraftEnv(map=0, task=None, clock=True, render_mode="rgb_array")
    env.reset(seed=0)
    rows = env.map_text.splitlines()
    frame = env.render()
    assert frame.dtype == np.uint8
    assert frame.shape == (len(rows) * CELL_PIXELS, len(rows[0]) * CELL_PIXELS, 3)
    assert cell(frame, 0, 0) == COLOURS["X"]
    for r, c, letter in env.objects:
        if (r, c) != env.position:
            assert cell(frame, r, c) == COLOURS[letter]
    start = env.position
    assert cell(frame, *start) == AGENT_COLOUR
    # The agent's square is inset: the cell's corner keeps the cell's own colour.
    k = CELL_PIXELS
    assert tuple(frame[start[0] * k, start[1] * k]) == COLOURS[" "]
    env.step(3)  # left, onto a floor cell
    frame = env.render()
    assert env.position != start
    assert cell(frame, *env.position) == AGENT_COLOUR
    assert cell(frame, *start) == COLOURS[rows[start[0]][start[1]].replace("A", " ")]
    day = frame
    while "is_night" not in env.labels:
        env.step(0)
    night = env.render()
    assert cell(night, 0, 0) == tuple(v // 2 for v in COLOURS["X"])
    assert night.max() < day.max()


def test_gymnasiums_frame_wrappers_take_the_rgb_array_frames():
    from gymnasium.wrappers import RenderCollection

    env = RenderCollection(gymnasium.make("lpopl/Craft-v0", render_mode="rgb_array"))
    env.reset(seed=0)
    for _ in range(3):
        env.step(0)
    frames = env.render()
    assert len(frames) == 4 and all(f.shape == frames[0].shape for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # the agent moved up


def test_tasks_may_be_a_list_and_options_switch_the_task():
    env = CraftEnv(tasks=["F a", Formula("F (got_iron & F used_factory)")], task=1)
    assert env.task == Formula("F (got_iron & F used_factory)")
    assert env.tasks[0] == Formula("F got_wood")
    _, info = env.reset(seed=0, options={"task": 0})
    assert info["formula"] == Formula("F got_wood") == env.task
    _, info = env.reset(seed=0, options={"task": "F s"})
    assert info["formula"] == Formula("F at_shelter")


def test_bad_actions_and_tasks():
    env = CraftEnv()
    env.reset(seed=0)
    for bad in (4, -1):
        with pytest.raises(ValueError, match="not one of 0"):
            env.step(bad)
    with pytest.raises(TypeError):
        env.step("up")
    env.step(np.int64(2))
    with pytest.raises(IndexError, match="out of range"):
        CraftEnv(task=10)
    with pytest.raises(lpopl.LtlError, match="unknown proposition `zz`") as e:
        CraftEnv(task="F zz")
    assert e.value.position == (2, 4)
    with pytest.raises(ValueError, match="slip probability"):
        CraftEnv(slip=1.5)


def test_bad_maps_raise_map_error_with_the_clis_message(cli, tmp_path):
    missing = str(tmp_path / "missing.txt")
    with pytest.raises(lpopl.MapError, match="no such file, and not a built-in map") as e:
        CraftEnv(map=missing)
    assert isinstance(e.value, ValueError)
    cases = {
        "ragged.txt": "XXXX\nXA X\nXX\nXXXX\n",
        "open.txt": "XXXX\nXA X\nXX X\n",
        "letter.txt": "XXXX\nXAzX\nXXXX\n",
        "empty.txt": "",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(lpopl.MapError) as e:
            CraftEnv(map=str(path))
        assert str(e.value).startswith(f"{path}:"), str(e.value)
        out = cli.run("map", "show", str(path))
        assert out.returncode == 1
        assert out.stderr == f"error: cannot load map `{path}`: {e.value}\n"
        with pytest.raises(lpopl.MapError):
            lpopl.optimal_steps(path, "sequence")
    with pytest.raises(lpopl.MapError):
        CraftEnv(map=10)
    with pytest.raises(TypeError):
        CraftEnv(map=1.5)
