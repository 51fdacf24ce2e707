"""Zero-shot composition with a box of actions (LPOPL-SAC): `model.predict` on a
formula the model has not learned runs the learned sub-tasks as options, each
option's policy its actor's mean, with exit models from rollouts in copies of the
environment — on the shipped zones agent and on a small point world."""

from pathlib import Path

import numpy as np
import pytest

import lpopl
from test_sac import CONFIG, OPTIMAL, Point

ZONES = Path(__file__).resolve().parents[2] / "models" / "zones"
# Tasks of DeepLTL's six (tasks/zones-bench.ltl), none of the agent's 20 training
# tasks: every action of theirs is composed.
HELD_OUT = [
    "F (green & (!blue U yellow)) & F red",
    "F (blue | green) & F yellow & F red",
    "!(red | yellow) U (blue & F green)",
    "F blue & (!blue U (green & F yellow))",
]
# The field layouts of seeds 100-102: training drew a layout per episode from
# random 64-bit seeds, so it saw none of these.
LAYOUTS = ["field:100", "field:101", "field:102"]


def zones_env(layout, task):
    # The agent was trained on random layouts, whose features are the lidar's.
    return lpopl.ZonesEnv(layout=layout, task=task, observation="lidar", max_episode_steps=100)


@pytest.fixture(scope="module")
def zones_model():
    return lpopl.LPOPL.load(ZONES, env=zones_env(LAYOUTS[0], HELD_OUT[0]))


def composed_episode(model, env, seed=0, rollouts=1, depth=3):
    """Runs one episode of the environment's task by composition; returns the
    actions, the last reward and the last info."""
    obs, info = env.reset(seed=seed)
    model.new_episode()
    actions, reward, done = [], 0.0, False
    while not done:
        action = model.predict(obs, info["formula"], info=info, env=env,
                               rollouts=rollouts, depth=depth)
        actions.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return actions, reward, info


def test_the_shipped_zones_agent_composes_held_out_tasks_on_new_layouts(zones_model):
    m = zones_model
    assert m._core.learner == "sac" and len(m.subtasks) == 20
    for task in HELD_OUT:
        assert task not in m.tasks
        for layout in LAYOUTS:
            env = zones_env(layout, task)
            actions, reward, info = composed_episode(m, env)
            assert reward == 1.0 and info["formula"].is_true, (task, layout)
            assert len(actions) < 100, (task, layout)


def test_a_composed_episode_stays_composed_past_a_learned_formula(zones_model):
    # The task becomes `!green U yellow`, a training task: the episode goes on
    # being planned (no member run unchecked across green), as the CLI runs it.
    task = "!green U ((blue | red) & (!green U yellow))"
    falsified, satisfied, through = 0, 0, 0
    for k in range(100, 130):
        env = zones_env(f"field:{k}", task)
        obs, info = env.reset(seed=0)
        zones_model.new_episode()
        reached, done, reward = False, False, 0.0
        try:
            while not done:
                learned = str(info["formula"]) in zones_model.tasks
                action = zones_model.predict(obs, info["formula"], info=info, env=env,
                                             rollouts=1, depth=3)
                if learned and zones_model.composing:
                    reached = True
                obs, reward, terminated, truncated, info = env.step(action)
                done = terminated or truncated
        except KeyError:
            continue  # no plan from the start on this layout
        falsified += bool(info["formula"].is_false)
        satisfied += reward > 0
        through += reached
    # Most episodes pass through the learned formula, and none is lost there.
    assert through >= 20, through
    assert falsified == 0 and satisfied >= 28, (falsified, satisfied)


def test_a_composed_action_is_a_float32_array_of_the_action_shape(zones_model):
    env = zones_env(LAYOUTS[0], HELD_OUT[0])
    obs, info = env.reset(seed=0)
    zones_model.new_episode()
    a = zones_model.predict(obs, info["formula"], info=info, env=env, rollouts=1)
    assert isinstance(a, np.ndarray) and a.dtype == np.float32
    assert a.shape == env.action_space.shape and env.action_space.contains(a)
    # The native call gives the flat vector (the same option, at the same state);
    # a learned formula an array too.
    adapter = zones_model._adapter
    craft, state, here, labels = zones_model._compose_args(info, env)
    raw = zones_model._core.compose_predict(
        adapter.features(obs), adapter.index(obs, info), adapter.bits(obs, info),
        str(info["formula"]), craft, state, here, 1, 4, labels,
    )
    assert isinstance(raw, np.ndarray) and raw.dtype == np.float32 and raw.shape == (2,)
    assert np.array_equal(raw, a.reshape(-1))
    learned = zones_model.predict(obs, "F red", info=info)
    assert learned.dtype == np.float32 and learned.shape == (2,)


def test_the_plan_of_a_held_out_zones_task(zones_model):
    env = zones_env(LAYOUTS[1], HELD_OUT[1])
    obs, info = env.reset(seed=0)
    plan = zones_model.plan(HELD_OUT[1], obs, info, env=env, rollouts=1, depth=3)
    assert plan.kind == "composed" and 0.0 < plan.value < 1.0 and not plan.exact
    assert plan.states[0].chosen and set(plan.states[0].chosen) <= set(zones_model.subtasks)
    assert plan.exit_models > 0 and plan.rollouts_run >= plan.exit_models


class Unsaid(lpopl.ZonesEnv):
    """The zones world without its list of the labels its states can have."""

    possible_labels = None


class Wrong(lpopl.ZonesEnv):
    """The zones world with a wrong list of the labels its states can have."""

    @property
    def possible_labels(self):
        return [frozenset({"red"}), frozenset({"green"})]


def test_composition_plans_over_the_labels_the_environment_can_have(zones_model):
    env = zones_env(LAYOUTS[0], HELD_OUT[0])
    labels = env.possible_labels
    assert frozenset() in labels and {frozenset({c}) for c in lpopl.zones.COLOURS} <= set(labels)
    obs, info = env.reset(seed=0)
    plan = zones_model.plan(HELD_OUT[0], obs, info, env=env, rollouts=1, depth=3)
    assert plan.kind == "composed" and plan.value > 0
    # Over every set of colours, `F green` may end in blue as well, where the task
    # does not move: no option takes the task's first edge.
    unsaid = Unsaid(layout=LAYOUTS[0], task=HELD_OUT[0], observation="lidar")
    obs, info = unsaid.reset(seed=0)
    plan = zones_model.plan(HELD_OUT[0], obs, info, env=unsaid, rollouts=1, depth=3)
    assert plan.kind == "none" and plan.missing
    wrong = Wrong(layout=LAYOUTS[0], task=HELD_OUT[0], observation="lidar")
    obs, info = wrong.reset(seed=0)
    with pytest.raises(ValueError, match="possible_labels lack the label of the observation"):
        zones_model.predict(obs, info["formula"], info=info, env=wrong)


class NoisyPoint(Point):
    """The point world with a push of noise each step, drawn from ``np_random``
    (which rollouts reseed in each copy)."""

    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        self.pos = np.clip(self.pos + self.np_random.normal(0.0, 0.02, 2), 0.0, 1.0)
        return self.pos.astype(np.float32), r, term, trunc, self._info()


def point_episode(model, env, formula, seed):
    """The composed actions of one episode of ``formula`` from ``env.reset(seed)``."""
    obs, info = env.reset(seed=seed)
    f = lpopl.Formula(formula)
    model.new_episode()
    actions = []
    for _ in range(40):
        a = model.predict(obs, f, info=info, env=env, rollouts=5)
        actions.append(a)
        obs, _, _, _, info = env.step(a)
        f = f.progress(info["labels"])
        if f.is_true or f.is_false:
            break
    return np.stack(actions), f


def test_the_same_seed_gives_the_same_composed_actions(point_model, tmp_path):
    point_model.save(tmp_path / "m")
    runs = []
    for _ in range(2):
        model = lpopl.LPOPL.load(tmp_path / "m", NoisyPoint())
        runs.append(point_episode(model, NoisyPoint(), "F (a & F b)", seed=4))
    assert runs[0][1].is_true and runs[1][1].is_true
    assert np.array_equal(runs[0][0], runs[1][0])
    # The noise matters: another episode seed, other actions.
    other, _ = point_episode(model, NoisyPoint(), "F (a & F b)", seed=5)
    assert other.shape != runs[0][0].shape or not np.array_equal(other, runs[0][0])


def test_a_zones_episode_composes_the_same_twice():
    runs = []
    for _ in range(2):
        env = zones_env(LAYOUTS[2], HELD_OUT[0])
        model = lpopl.LPOPL.load(ZONES, env=env)
        actions, _, _ = composed_episode(model, env, seed=3)
        runs.append(np.stack(actions))
    assert runs[0].shape == runs[1].shape and np.array_equal(runs[0], runs[1])


class NoCopy(Point):
    """The point world, which refuses to be copied."""

    def __deepcopy__(self, memo):
        raise RuntimeError("this environment holds a live connection")


@pytest.fixture(scope="module")
def point_model():
    m = lpopl.LPOPL(Point(), ["F a", "F b"], seed=0, config=CONFIG, optimal=OPTIMAL)
    m.learn(6000, progress=False)
    return m


def test_a_sac_model_composes_on_any_copyable_box_environment(point_model):
    # `a` then `b`: learned as two tasks, never in that order.
    env = Point()
    obs, info = env.reset(seed=0)
    f = lpopl.Formula("F (a & F b)")
    point_model.new_episode()
    seen = []
    for _ in range(40):
        a = point_model.predict(obs, f, info=info, env=env, rollouts=1)
        assert a.dtype == np.float32 and a.shape == (2,)
        obs, _, _, _, info = env.step(a)
        seen.append(set(info["labels"]))
        f = f.progress(info["labels"])
        if f.is_true:
            break
    assert f.is_true
    # `a` was reached before `b`.
    assert min(i for i, s in enumerate(seen) if "a" in s) < min(
        i for i, s in enumerate(seen) if "b" in s)


def test_bad_composition_inputs_give_clear_errors(point_model):
    env = Point()
    obs, info = env.reset(seed=0)
    a = point_model._adapter
    args = (a.features(obs), a.index(obs, info), a.bits(obs, info), "F (a & F b)")
    with pytest.raises(ValueError, match="needs the environment to copy"):
        point_model._core.compose_predict(*args, None, None, None, 1, 3)
    with pytest.raises(ValueError, match="1 features where the model takes 2"):
        point_model._core.compose_predict(
            np.zeros(1, np.float32), *args[1:], None, None, a.around(env), 1, 3)
    with pytest.raises(ValueError, match="pass info"):
        point_model.predict(obs, "F (a & F b)")
    # (A formula of its own: the plans made so far keep their copies.)
    bad = NoCopy()
    obs, info = bad.reset(seed=0)
    with pytest.raises(lpopl.EnvError, match="a copy of the environment for a rollout") as e:
        point_model.predict(obs, "F (b & F a)", info=info, env=bad, rollouts=1)
    assert isinstance(e.value.__cause__, TypeError)
    assert "deep-copyable" in str(e.value.__cause__)


def test_sac_l_has_no_options_to_compose():
    m = lpopl.SACL(Point(), ["F a", "F b"], config=CONFIG, optimal=OPTIMAL)
    obs, info = Point().reset(seed=0)
    with pytest.raises(ValueError, match="composition needs an LPOPL model"):
        m.predict(obs, "F (a & F b)", info=info)
