"""lpopl.LetterEnv: the letter world as a Gymnasium environment."""

import copy
import pathlib
import warnings
from collections import deque

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lpopl
from lpopl import Formula, LetterEnv
from lpopl.letter import CELL_PIXELS, COLOURS, EMPTY_COLOUR, TIME_LIMIT

# Action index -> (row step, column step): up, down, left, right.
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]

SMALL = """
.a.....
.......
..b....
.......
.......
.......
......c
"""


def grid(text):
    """The layout text as seven rows of characters."""
    rows = [line.strip() for line in text.splitlines() if line.strip()]
    assert len(rows) == 7 and all(len(r) == 7 for r in rows)
    return rows


def view(obs):
    """The observation as ``[channel, row, col]``."""
    return obs.reshape(13, 7, 7)


def checked(**kwargs):
    """`check_env` on the registered environment, every warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make("lpopl/Letter-v0", disable_env_checker=True, **kwargs)
        check_env(env.unwrapped)
        env.close()


def test_check_env_passes_without_warnings():
    checked()
    checked(task="F (a & F b)", render_mode="rgb_array")
    checked(task="!a U b", layout=SMALL, render_mode="ansi")


def test_registered_and_spaces():
    env = gymnasium.make("lpopl/Letter-v0", task="F a")
    assert env.spec.max_episode_steps == TIME_LIMIT == 75
    u = env.unwrapped
    assert isinstance(u, LetterEnv)
    assert u.action_space == gymnasium.spaces.Discrete(4)
    assert u.observation_space == gymnasium.spaces.Box(0.0, 1.0, (637,), np.float32)
    assert u.metadata["render_modes"] == ["ansi", "rgb_array"]
    assert u.propositions == list("abcdefghijkl")
    assert lpopl.letter.ACTIONS == ("up", "down", "left", "right")


def test_the_same_seed_gives_the_same_layout_and_observation():
    a, b = LetterEnv(), LetterEnv()
    oa, ia = a.reset(seed=5)
    ob, ib = b.reset(seed=5)
    assert a.layout_text == b.layout_text
    assert oa.tobytes() == ob.tobytes() and ia["state"] == ib["state"] == 0
    for action in [3, 3, 1, 2, 0, 0]:
        sa, sb = a.step(action), b.step(action)
        assert sa[0].tobytes() == sb[0].tobytes() and sa[1:4] == sb[1:4]
        assert sa[4]["labels"] == sb[4]["labels"]
    # A second reset with the same seed gives the same layout again.
    a.reset(seed=5)
    assert a.layout_text == b.layout_text
    layouts = set()
    for seed in range(6):
        a.reset(seed=seed)
        layouts.add(a.layout_text)
    assert len(layouts) == 6
    assert a.reset(seed=6)[0].tobytes() != b.reset(seed=7)[0].tobytes()


def test_every_random_layout_has_each_letter_twice():
    env = LetterEnv()
    for seed in range(5):
        env.reset(seed=seed)
        text = "".join(grid(env.layout_text))
        assert text[0] == "."
        assert all(text.count(letter) == 2 for letter in "abcdefghijkl")
        assert text.count(".") == 25


def test_the_observation_agrees_with_the_layout():
    env = LetterEnv()
    env.reset(seed=11)
    rows = grid(env.layout_text)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs, _, _, _, info = env.step(int(rng.integers(4)))
        r, c = env.position
        assert info["state"] == r * 7 + c
        v = view(obs)
        assert v.dtype == np.float32 and set(np.unique(v)) <= {0.0, 1.0}
        agent = np.zeros((7, 7), np.float32)
        agent[3, 3] = 1.0
        assert (v[12] == agent).all()
        for vr in range(7):
            for vc in range(7):
                ch = rows[(r + vr - 3) % 7][(c + vc - 3) % 7]
                want = [float(ch == letter) for letter in "abcdefghijkl"]
                assert list(v[:12, vr, vc]) == want
        assert env.labels == info["labels"] == (
            frozenset() if rows[r][c] == "." else frozenset(rows[r][c])
        )


def test_stepping_onto_letters_gives_labels_and_reward():
    env = LetterEnv(task="F (a & F b)", layout=SMALL)
    obs, info = env.reset(seed=0)
    assert info["labels"] == frozenset() and info["formula"] == Formula("F (a & F b)")
    assert env.fixed_layout and env.position == (0, 0)
    # right onto a: the task progresses, no reward yet.
    obs, reward, term, trunc, info = env.step(3)
    assert info["labels"] == frozenset({"a"}) and reward == 0.0 and not term
    assert info["formula"] == Formula("F b") and info["state"] == 1
    assert view(obs)[0, 3, 3] == 1.0
    # down, down, right onto b (2, 2): reward 1 and terminated.
    env.step(1)
    _, reward, term, _, info = env.step(1)
    assert info["labels"] == frozenset() and reward == 0.0 and not term
    _, reward, term, trunc, info = env.step(3)
    assert info["labels"] == frozenset({"b"})
    assert (reward, term, trunc) == (1.0, True, False) and info["formula"].is_true
    # The moves wrap: up from row 0 is row 6, left from column 0 is column 6.
    env.reset(seed=0)
    env.step(0)
    assert env.position == (6, 0)
    _, _, _, _, info = env.step(2)
    assert env.position == (6, 6) and info["labels"] == frozenset({"c"})


def test_avoidance_falsifies():
    env = LetterEnv(task="!a U b", layout=SMALL)
    env.reset(seed=0)
    _, reward, term, trunc, info = env.step(3)
    assert (reward, term, trunc) == (0.0, True, False) and info["formula"].is_false


def test_truncation_at_75_steps():
    # Row 1 holds no letter: the task neither holds nor fails there.
    env = LetterEnv(task="F (c & F a)", layout=SMALL)
    env.reset(seed=0)
    for t in range(1, TIME_LIMIT + 1):
        # Walk right along row 1, which holds no letter.
        _, reward, term, trunc, _ = env.step(3 if t > 1 else 1)
        assert not term and reward == 0.0
        assert trunc == (t == TIME_LIMIT)
    assert env.elapsed_steps == TIME_LIMIT == env.max_episode_steps
    free = LetterEnv(task=None, max_episode_steps=None)
    free.reset(seed=0)
    for _ in range(TIME_LIMIT + 5):
        _, _, term, trunc, _ = free.step(0)
        assert not term and not trunc


def bfs_steps(layout_text, task):
    """The fewest steps that make `task` true from (0, 0), by breadth-first search
    over (cell, progressed formula) with `Formula.progress`."""
    rows = grid(layout_text)

    def label(r, c):
        return [] if rows[r][c] == "." else [rows[r][c]]

    f0 = Formula(task).progress(label(0, 0))
    if f0.is_true:
        return 0
    seen = {((0, 0), f0)}
    queue = deque([((0, 0), f0, 0)])
    while queue:
        (r, c), f, d = queue.popleft()
        for dr, dc in MOVES:
            nr, nc = (r + dr) % 7, (c + dc) % 7
            g = f.progress(label(nr, nc))
            if g.is_true:
                return d + 1
            if g.is_false or ((nr, nc), g) in seen:
                continue
            seen.add(((nr, nc), g))
            queue.append(((nr, nc), g, d + 1))
    return None


@pytest.mark.parametrize(
    "task", ["F a", "F (a & F b)", "!c U d", "F (e & F (f & F g))", "F a & F l"]
)
def test_the_optimum_equals_a_brute_force_search(task):
    env = LetterEnv(task=task)
    for seed in range(3):
        env.reset(seed=seed)
        want = bfs_steps(env.layout_text, task)
        assert env.optimal_steps() == want
        path = env.optimal_path()
        assert (path is None) == (want is None)
        if path is None:
            continue
        assert len(path) == want
        # Walking the path satisfies the task on its last step, with reward 1.
        for i, action in enumerate(path):
            _, reward, term, _, _ = env.step(action)
            assert term == (i == len(path) - 1)
        assert reward == 1.0


def test_the_optimum_of_an_impossible_task_is_none():
    # No d on the layout; no cell holds two letters.
    for task in ["F d", "F (a & b)"]:
        env = LetterEnv(task=task, layout=SMALL)
        env.reset(seed=0)
        assert env.optimal_steps() is None and env.optimal_path() is None
        assert bfs_steps(SMALL, task) is None


def test_render_ansi_and_rgb_array():
    env = LetterEnv(layout=SMALL, render_mode="ansi")
    env.reset(seed=0)
    env.step(3)
    text = env.render()
    assert text.splitlines() == [".A.....", ".......", "..b...."] + ["......."] * 3 + [
        "......c"
    ]
    rgb = LetterEnv(render_mode="rgb_array")
    rgb.reset(seed=2)
    frame = rgb.render()
    assert frame.shape == (7 * CELL_PIXELS, 7 * CELL_PIXELS, 3) and frame.dtype == np.uint8
    rows = grid(rgb.layout_text)
    for r in range(7):
        for c in range(7):
            corner = tuple(frame[r * CELL_PIXELS, c * CELL_PIXELS])
            assert corner == COLOURS.get(rows[r][c], EMPTY_COLOUR)
    assert len(set(COLOURS.values())) == 12
    assert LetterEnv().render() is None


def test_layout_arguments_and_errors():
    assert LetterEnv(layout="random:0").layout_text == "\n".join(
        [".f.cjg.", "..jd.i.", "hle..l.", "...b..c", "..d.afk", "ab.....", "igekh.."]
    ) + "\n"
    assert LetterEnv(layout=None).fixed_layout is False
    with pytest.raises(lpopl.MapError, match="7 rows, not 1"):
        LetterEnv(layout="abc")
    with pytest.raises(lpopl.MapError):
        LetterEnv(layout="a" + SMALL.strip()[1:])
    with pytest.raises(TypeError):
        LetterEnv(layout=3)
    with pytest.raises(ValueError, match="no tasks"):
        LetterEnv(task=0)
    env = LetterEnv(task=1, tasks=["F a", "F b"])
    assert env.task == Formula("F b")
    with pytest.raises(ValueError, match="not one of 0 \\(up\\)"):
        env.reset(seed=0)
        env.step(4)
    with pytest.raises(lpopl.LtlError):
        LetterEnv(task="F got_wood")


def test_deepcopy_is_independent():
    env = LetterEnv()
    env.reset(seed=1)
    env.step(3)
    other = copy.deepcopy(env)
    env.step(1)
    assert other.position == (0, 1) and other.elapsed_steps == 1


def test_the_shipped_agent_composes_a_new_task_optimally():
    # models/letter holds the weights of a training run over the 288 tasks of
    # letter-train-pairs; `!c U (d & F e)` is none of them, so every action comes
    # from composition, run by rollouts in copies of the environment (exact: the
    # world is deterministic).
    root = pathlib.Path(__file__).resolve().parents[2]
    task = "!c U (d & F e)"
    env = lpopl.LetterEnv(task=task)
    model = lpopl.LPOPL.load(root / "models" / "letter", env=env)
    assert task not in model.tasks and len(model.subtasks) == 288
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        optimum = env.unwrapped.optimal_steps()
        model.new_episode()
        steps, reward, done = 0, 0.0, False
        while not done:
            action = model.predict(obs, info["formula"], info=info, env=env)
            obs, reward, terminated, truncated, info = env.step(action)
            steps, done = steps + 1, terminated or truncated
        assert (reward, steps) == (1.0, optimum), seed
