"""Zero-shot composition from Python: `model.predict` on a formula the model has
not learned, and `model.plan` — exit models from rollouts on a small grid
defined here, and exact ones on the craft world against `lpopl eval`."""

from pathlib import Path

import gymnasium
import pytest
from gymnasium import spaces

import lpopl

REPO = Path(__file__).resolve().parents[2]

# A 3 x 5 ring around a wall: the agent starts top left; `h` lies on the short
# way to `c` (the top row), `b` on the long way round (the bottom row).
#
#   S . h . c
#   . X X X .
#   . . . b .
LAYOUT = ["S.h.c", ".XXX.", "...b."]
MOVES = [(-1, 0), (0, 1), (1, 0), (0, -1)]


class Ring(gymnasium.Env):
    """A deterministic grid: ``info["labels"]`` holds the letter of the agent's
    cell; the observation is the cell index."""

    def __init__(self):
        self.action_space = spaces.Discrete(4)
        self.observation_space = spaces.Discrete(15)
        self.pos = (0, 0)

    def _info(self):
        ch = LAYOUT[self.pos[0]][self.pos[1]]
        return {"labels": frozenset([ch] if ch in "bch" else [])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = (0, 0)
        return self.pos[0] * 5 + self.pos[1], self._info()

    def step(self, action):
        dr, dc = MOVES[int(action)]
        r, c = self.pos[0] + dr, self.pos[1] + dc
        if 0 <= r < 3 and 0 <= c < 5 and LAYOUT[r][c] != "X":
            self.pos = (r, c)
        return self.pos[0] * 5 + self.pos[1], 0.0, False, False, self._info()


FAST = {"train": {"test_every": 250, "epsilon": {"steps": 1000}, "curriculum": {"min_steps": 500}}}


@pytest.fixture(scope="module")
def ring_model():
    # One task: its sub-tasks `F (b & F c)` and `F c` are the options.
    m = lpopl.LPOPL(Ring(), ["F (b & F c)"], learner="tabular", seed=0, config=FAST,
                    propositions=["b", "c", "h"])
    m.learn(4000, progress=False)
    assert m.curve[-1]["scores"][0] == pytest.approx(0.9**7)  # 5 steps to b, 3 to c
    return m


def run(model, formula, env, max_steps=50, **kw):
    """A closed-loop episode of ``formula`` by ``model.predict``: (outcome, steps)."""
    f = lpopl.Formula(formula)
    model.new_episode()
    obs, info = env.reset(seed=0)
    f = f.progress(info["labels"])
    for t in range(1, max_steps + 1):
        obs, _, _, _, info = env.step(model.predict(obs, f, info, env=env, **kw))
        f = f.progress(info["labels"])
        if f.is_true:
            return "satisfied", t
        if f.is_false:
            return "falsified", t
    return "timeout", max_steps


def test_a_held_out_task_runs_two_learned_sub_tasks_in_a_new_order(ring_model):
    m = ring_model
    # `F (c & F b)` has the sub-task `F b`, which the model has not learned.
    with pytest.raises(KeyError, match="not a task or sub-task this model has learned"):
        obs, info = Ring().reset()
        m.predict(obs, "F (c & F b)", info, compose=False)
    plan = m.plan("F (c & F b)")
    assert plan and plan.kind == "composed" and not plan.exact
    assert (plan.rollouts, plan.depth) == (20, 4)
    assert "estimated from 20 rollouts per option" in str(plan)
    # `F c` first (the top row, 4 steps), then `F (b & F c)` until it reaches b
    # (3 steps): 7 steps, value 0.9^6.
    assert [(s.formula, s.chosen) for s in plan.states] == [
        ("F (c & F b)", ["F c"]),
        ("F b", ["F (b & F c)"]),
    ]
    assert plan.value == pytest.approx(0.9**6)
    assert plan.rollouts_run >= 20 * 2 and plan.exit_models >= 2
    assert run(m, "F (c & F b)", Ring()) == ("satisfied", 7)


def test_an_option_that_would_falsify_the_task_is_not_chosen(ring_model):
    m = ring_model
    # `(!h U c) & F b`: `F c` from the start takes the top row over h (it would
    # falsify the task, though c-then-b is the shorter way: 7 steps); the plan goes
    # round by b first (5 steps), then to c (3).
    plan = m.plan("(!h U c) & F b")
    first = plan.states[0]
    assert first.chosen == ["F (b & F c)"]
    assert "F c" not in first.allowed
    assert plan.states[1].formula == "!h U c" and plan.states[1].chosen == ["F c"]
    assert plan.value == pytest.approx(0.9**7)
    assert run(m, "(!h U c) & F b", Ring()) == ("satisfied", 8)
    # `!h U c` alone: the only option that reaches c crosses h: no plan, and the
    # edge to true is missing; predict refuses.
    none = m.plan("!h U c")
    assert not none and none.kind == "none" and none.states == []
    assert none.missing == ["!h U c → true"]
    obs, info = Ring().reset()
    m.new_episode()
    with pytest.raises(KeyError, match="no composed plan"):
        m.predict(obs, "!h U c", info, env=Ring())


def test_learned_formulas_bad_formulas_and_other_algorithms(ring_model):
    m = ring_model
    learned = m.plan("F c")
    assert learned.kind == "learned" and [s.formula for s in learned.states] == ["F c"]
    env = Ring()
    obs, info = env.reset()
    # A learned formula runs on its own Q-function whatever compose says.
    assert m.predict(obs, "F c", info) == m.predict(obs, "F c", info, compose=False)
    with pytest.raises(lpopl.LtlError, match="unknown proposition"):
        m.predict(obs, "F zz", info)
    with pytest.raises(lpopl.LtlError, match="co-safe"):
        m.plan("G b")
    with pytest.raises(ValueError, match="pass info"):
        m.predict(obs, "F (c & F b)")
    hrl = lpopl.HRLL(Ring(), ["F (b & F c)"], learner="tabular", config=FAST)
    with pytest.raises(ValueError, match="composition needs an LPOPL model"):
        hrl.predict(obs, "F (c & F b)", info)


def test_the_same_seed_gives_the_same_plan(ring_model):
    a = ring_model.plan("(!h U c) & F b", rollouts=5, depth=2)
    b = ring_model.plan("(!h U c) & F b", rollouts=5, depth=2)
    assert a == b and a.rollouts == 5


def test_on_the_craft_world_python_composes_as_lpopl_eval(cli, tmp_path):
    """The same training through Python and natively (the curves agree, so do the
    greedy policies); then the Python plans and closed-loop episodes of held-out
    tasks against `lpopl eval --tasks` on the native run."""
    train = str(REPO / "tasks/zero-shot/train-mixed-10.ltl")
    steps = "20000"
    cli.ok(
        "train", "--learner", "tabular", "--tasks", train, "--map", "0", "--steps", steps,
        "--seed", "0", "--quiet", "--save", "--out", str(tmp_path / "native"),
    )
    tasks = [str(f) for f in lpopl.task_set(train)]
    model = lpopl.LPOPL(
        lpopl.CraftEnv(map=0, task=None, tasks=train),
        tasks,
        learner="tabular",
        seed=0,
        state=lambda obs, info: info["state"],
        optimal=lpopl.optimal_steps(0, train),
    )
    model.learn(int(steps), progress=False)
    held = [str(f) for f in lpopl.task_set(str(REPO / "tasks/zero-shot/heldout-mixed.ltl"))][:6]
    (tmp_path / "held.ltl").write_text("\n".join(held) + "\n")
    report = cli.json("eval", "--load", str(tmp_path / "native"), "--tasks",
                      str(tmp_path / "held.ltl"), "--json")
    composed = 0
    for t, formula in zip(report["tasks"], held):
        plan = model.plan(formula)
        assert plan.exact and plan.models == "exact"
        want = {"learned": "learned", "composed": "composed", "none": "none"}[t["plan"]]
        assert plan.kind == want, formula
        if t["plan"] == "learned":
            continue
        best = 0.9 ** (t["optimal_steps"] - 1)
        assert plan.value / best == pytest.approx(t["planned_score"], abs=1e-9), formula
        if t["plan"] == "none":
            # The CLI plans every task of the file in one composer and names the
            # edges no pair of any task realises; here only this task's pairs count.
            assert plan.states == [] and set(t["missing"]) <= set(plan.missing)
            continue
        composed += 1
        env = lpopl.CraftEnv(map=0, task=None)
        outcome, n = run(model, formula, env, max_steps=100)
        assert (outcome, n) == (t["outcome"], t["steps"]), formula
    assert composed >= 3


class SlipperyRing(Ring):
    """The ring where, with probability 0.2, the action taken is a random one
    (drawn from ``np_random``, which each rollout's copy has reseeded)."""

    def step(self, action):
        if self.np_random.random() < 0.2:
            action = int(self.np_random.integers(4))
        return super().step(action)


class BrokenRing(Ring):
    """The ring that raises once ``broken`` is set (as the copies the rollouts
    run in inherit it)."""

    broken = False

    def step(self, action):
        if self.broken:
            raise RuntimeError("the ring broke")
        return super().step(action)


def test_rollouts_see_a_slippery_world_and_repeat_for_the_same_seed():
    def model():
        # Its own model: exit models are cached per state for the model's life,
        # for one environment's dynamics.
        m = lpopl.LPOPL(Ring(), ["F (b & F c)"], learner="tabular", seed=0, config=FAST,
                        propositions=["b", "c", "h"])
        return m.learn(4000, progress=False)

    env = SlipperyRing()
    env.reset(seed=3)
    plan = model().plan("F (c & F b)", env=env, rollouts=50)
    # Slips lengthen the runs: the estimated value is below the deterministic
    # world's 0.9^6, and still positive.
    assert 0 < plan.value < 0.9**6 - 0.01
    assert model().plan("F (c & F b)", env=env, rollouts=50) == plan


def test_an_exception_in_a_rollout_raises_env_error():
    # A fresh model (the ring model's exit models from the start are cached).
    m = lpopl.LPOPL(Ring(), ["F (b & F c)"], learner="tabular", seed=0, config=FAST,
                    propositions=["b", "c", "h"])
    m.learn(1000, progress=False)
    env = BrokenRing()
    obs, info = env.reset()
    env.broken = True
    with pytest.raises(lpopl.EnvError, match="the ring broke") as e:
        m.predict(obs, "F (c & F b)", info, env=env)
    assert isinstance(e.value.__cause__, RuntimeError)
