"""LPOPL and the baselines on any Gymnasium environment.

The learners are the Rust library's (the same code as ``lpopl train``); the only
Python on the hot path is the environment's own ``step`` (and the ``labels`` and
``state`` callables). See :class:`LPOPL`.
"""

from __future__ import annotations

import copy
import numbers
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from ._lpopl import EnvError, Formula, Model
from .env import CraftEnv

__all__ = ["LPOPL", "DQNL", "SACL", "HRLE", "HRLL", "EnvError", "Plan", "PlanState"]

Labels = Callable[[Any, dict], Iterable[str]]
State = Callable[[Any, dict], int]


def _info_labels(obs: Any, info: dict) -> Iterable[str]:
    try:
        return info["labels"]
    except (KeyError, TypeError):
        raise KeyError(
            "the environment's info has no 'labels': pass labels=callable(obs, info) "
            "returning the names of the propositions true in the state"
        ) from None


class _Adapter:
    """What the Rust side calls: one copy of the user's environment, with the
    observation turned into features, a dense state index and a label bit set.

    Copies made by :meth:`fork` share the table of discovered states, so a state
    has one index in training and in tests.
    """

    def __init__(
        self,
        template: gymnasium.Env,
        env: Optional[gymnasium.Env],
        labels: Labels,
        state: Optional[State],
        features: bool,
        strict: bool,
        index: Optional[dict] = None,
        order: Optional[list] = None,
    ) -> None:
        self.template = template
        self.env = env
        self.custom_labels = labels is not _info_labels
        self._labels = labels
        self._state = state
        self._features = features
        self._strict = strict
        self._index = {} if index is None else index
        self._order = [] if order is None else order
        self._bits: dict[str, int] = {}
        self._names: list[str] = []
        space = template.observation_space
        self._space = space
        self._box = isinstance(space, spaces.Box)
        acts = template.action_space
        if isinstance(acts, spaces.Box):
            low = np.asarray(acts.low, dtype=np.float64).reshape(-1)
            high = np.asarray(acts.high, dtype=np.float64).reshape(-1)
            self._actions = ("box", int(low.size), low.tolist(), high.tolist())
            self._action_shape = acts.shape
            self._action_dtype = acts.dtype
        else:
            self._actions = ("discrete", int(acts.n), [], [])
            self._action_shape = None
        self.num_actions = self._actions[1]
        self.num_features = int(spaces.flatdim(space)) if features else 0
        self.num_states = int(space.n) if isinstance(space, spaces.Discrete) else 0

    # -- called by Rust ---------------------------------------------------------

    def action_space_of(self):
        return self._actions

    def bind(self, names: Sequence[str]) -> None:
        self._names = list(names)
        self._bits = {n: 1 << i for i, n in enumerate(self._names)}

    def fork(self) -> "_Adapter":
        return _Adapter(
            self.template,
            _copy_env(self.template),
            self._labels,
            self._state,
            self._features,
            self._strict,
            self._index,
            self._order,
        )

    def around(self, env: gymnasium.Env) -> "_Adapter":
        """An adapter around ``env`` as it is (not copied, never stepped: the
        planner copies it with :meth:`snapshot`)."""
        return _Adapter(
            self.template,
            env,
            self._labels,
            self._state,
            self._features,
            self._strict,
            self._index,
            self._order,
        )

    def snapshot(self, seed: int) -> "_Adapter":
        """A copy of this adapter's environment in its current state, for one
        rollout: ``copy.deepcopy``, with ``np_random`` of the copy reseeded from
        ``seed`` (so that rollouts from one state differ where the environment
        draws from it)."""
        try:
            env = copy.deepcopy(self.env)
        except Exception as e:  # noqa: BLE001 — any failure: say what rollouts need
            raise TypeError(
                f"cannot copy the environment in its state ({type(e).__name__}: {e}); "
                "composition by rollouts runs the options in deep copies of it: make it "
                "deep-copyable"
            ) from e
        try:
            env.unwrapped.np_random = np.random.default_rng(seed)
        except AttributeError:
            pass
        return self.around(env)

    def reset(self, seed: int):
        obs, info = self.env.reset(seed=seed)
        return (*self._observe(obs, info), False, False)

    def step(self, action):
        if self._action_shape is not None:
            action = np.asarray(action, dtype=self._action_dtype).reshape(self._action_shape)
        obs, _reward, terminated, truncated, info = self.env.step(action)
        f, s, b = self._observe(obs, info)
        return f, s, b, bool(terminated), bool(truncated)

    def states(self) -> list:
        return list(self._order)

    def set_states(self, states: Sequence[int]) -> None:
        self._index.clear()
        self._order.clear()
        for s in states:
            self._index[s] = len(self._order)
            self._order.append(s)

    # -- observation → (features, state, bits) ---------------------------------

    def features(self, obs: Any) -> Optional[np.ndarray]:
        if not self._features:
            return None
        if self._box:
            return np.ascontiguousarray(obs, dtype=np.float32).reshape(-1)
        return np.asarray(spaces.flatten(self._space, obs), dtype=np.float32)

    def index(self, obs: Any, info: Optional[dict]) -> int:
        if self._state is not None:
            s = self._state(obs, info if info is not None else {})
            if isinstance(s, bool) or not isinstance(s, numbers.Integral):
                raise TypeError(f"state(obs, info) returned {s!r}, not an int")
            s = int(s)
        elif self.num_states:
            s = int(obs)
        else:
            return 0
        i = self._index.get(s)
        if i is None:
            i = self._index[s] = len(self._order)
            self._order.append(s)
        return i

    def bits(self, obs: Any, info: Optional[dict]) -> int:
        names = self._labels(obs, info if info is not None else {})
        if isinstance(names, str):
            raise TypeError(
                f"labels(obs, info) returned the string {names!r}: return an iterable "
                "of proposition names"
            )
        return self.names_bits(names)

    def names_bits(self, names: Iterable[str]) -> int:
        """The label bit set of the proposition ``names`` (a name of no
        proposition: an error with ``strict``, else left out)."""
        b = 0
        for n in names:
            bit = self._bits.get(n)
            if bit is None:
                if self._strict:
                    raise ValueError(
                        f"label {n!r} names no proposition of the tasks "
                        f"({', '.join(self._names)})"
                    )
                continue
            b |= bit
        return b

    def _observe(self, obs: Any, info: dict):
        return self.features(obs), self.index(obs, info), self.bits(obs, info)


def _copy_env(env: gymnasium.Env) -> gymnasium.Env:
    """An independent copy of ``env``: a deep copy, else ``gymnasium.make(env.spec)``."""
    try:
        return copy.deepcopy(env)
    except Exception as deep:  # noqa: BLE001 — any failure: try the registry
        if env.spec is None:
            raise TypeError(
                f"cannot copy the environment ({type(deep).__name__}: {deep}); lpopl "
                "trains and tests in copies of it: make it deep-copyable, or "
                "register it with gymnasium so that gymnasium.make(env.spec) rebuilds it"
            ) from deep
        return gymnasium.make(env.spec)


class LPOPL:
    """LPOPL on a Gymnasium environment: one Q-function per sub-task of the tasks,
    all learned off-policy from every transition (the paper's algorithm; the
    learners are the Rust library's).

    Arguments:

    - ``env``: a Gymnasium environment with a ``Discrete`` action space, or a
      ``Box`` of finite bounds (with ``learner="sac"``). lpopl
      trains and tests in copies of it (``copy.deepcopy``, else
      ``gymnasium.make(env.spec)``); ``env`` itself is not stepped.
    - ``tasks``: co-safe LTL formulas (strings or :class:`Formula`), over
      propositions that ``labels`` reports.
    - ``labels``: ``callable(obs, info) -> iterable of proposition names`` true in
      the state [default: ``info["labels"]``]. A name that no task mentions is
      ignored, unless ``strict=True``.
    - ``learner``: ``"dqn"`` (features: the observation flattened to float32 with
      ``gymnasium.spaces.flatten``), ``"shared-dqn"`` (features as for DQN; one
      network whose torso all sub-tasks share, one head each: for many sub-tasks
      over a wide observation) or ``"tabular"`` (needs a state index: the
      observation of a ``Discrete`` space, or ``state``) for ``Discrete``
      actions; ``"sac"`` (features as for DQN; one soft actor-critic per
      sub-task, sharing one replay buffer) for ``Box`` actions [default:
      ``"sac"`` for a ``Box`` action space, else ``"dqn"``].
    - ``seed``: the run's seed; the same seed gives the same run [default: 0].
    - ``config``: settings in ``config.toml``'s schema, a dict
      (``{"dqn": {"bank": {"hidden": [64, 64, 64]}}}``) or a TOML file. The
      feature divisor defaults to 1 here (the features as they are).
    - ``state``: ``callable(obs, info) -> int``, a state's identity for the
      tabular learner and HRL's meta-controller; states are numbered as they come
      and the tables grow.
    - ``optimal``: the fewest steps of each task from the start (None for a task
      that cannot be satisfied), when known: test scores are then normalised as in
      the paper; without it they are the discounted rewards ``γ^(t-1)``.
    - ``strict``: a label naming no proposition of the tasks raises ``ValueError``.
    - ``semantics``: how the tasks are read, ``"cosafe"`` (the paper's) or
      ``"ltlf"`` (finite traces: ``G``, ``R``, ``W``, ``WX``; a task is satisfied
      at the first step at which the trace so far satisfies it) [default: that of
      the :class:`Formula` tasks, else ``"cosafe"``]; ``train.semantics`` in
      ``config``.
    - ``propositions``: the propositions the tasks may name, in order (bit order
      of the labels; it fixes the order of the sub-tasks, and so a DQN run's
      initial networks) [default: ``env.unwrapped.propositions`` if the
      environment has it, as :class:`CraftEnv` does, else the order in which the
      tasks name them]. A task naming another proposition is an error.

    The environment's reward is ignored: the tasks give the reward. An episode
    ends when its task becomes true or false, or when the environment terminates
    or truncates it.
    """

    _algo = "lpopl"

    def __init__(
        self,
        env: gymnasium.Env,
        tasks: Sequence[Union[str, Formula]],
        labels: Optional[Labels] = None,
        learner: Optional[str] = None,
        seed: int = 0,
        config: Union[None, dict, str, os.PathLike] = None,
        state: Optional[State] = None,
        optimal: Optional[Sequence[Optional[int]]] = None,
        strict: bool = False,
        propositions: Optional[Sequence[str]] = None,
        semantics: Optional[str] = None,
    ) -> None:
        if learner is None:
            learner = _default_learner(env)
        self._adapter = _make_adapter(env, labels, state, learner, strict, self._algo)
        if isinstance(tasks, (str, Formula)):
            tasks = [tasks]
        texts = [str(t) for t in tasks]
        if semantics is None:
            # Formula tasks say how they are read; strings are co-safe.
            kinds = {t.semantics for t in tasks if isinstance(t, Formula)}
            semantics = kinds.pop() if len(kinds) == 1 else None
        self._core = Model(
            self._adapter,
            self._algo,
            texts,
            learner,
            int(seed),
            config,
            None if optimal is None else list(optimal),
            _propositions(env, propositions),
            semantics,
        )
        self.env = env

    def learn(
        self,
        total_timesteps: int,
        test_every: Optional[int] = None,
        test_steps: Optional[int] = None,
        out: Union[None, str, os.PathLike] = None,
        callback: Optional[Callable[[dict], Optional[bool]]] = None,
        progress: bool = True,
        fresh: bool = False,
        save: bool = False,
    ) -> "LPOPL":
        """Trains for ``total_timesteps`` steps with the paper's loop (curriculum,
        ε schedule, one update of every sub-task per step), testing every task
        greedily on a fresh ``reset`` every ``test_every`` steps (at most
        ``test_steps`` steps each) [defaults: the configuration's, 100 and 100].

        - ``callback(point)`` sees every test point, a dict with ``step``,
          ``scores`` (one per task) and ``mean``; returning ``False`` stops.
        - ``out``: a run folder, written as ``lpopl train`` writes it
          (``config.toml``, ``curve.csv`` as it goes, checkpoints, ``summary.json``;
          ``save=True`` keeps the agent too). The run starts from this model's
          settings; an interrupted one resumes from its checkpoint (the episode
          under way restarts), a finished one is not run again, and one with other
          settings is refused unless ``fresh=True``.
        - Without ``out``, training continues with what the model has learned.
        - Ctrl-C stops at the next test point (a run folder keeps a checkpoint)
          and raises ``KeyboardInterrupt``.

        Returns the model; ``model.curve`` holds the test points of the last call.
        """
        points = self._core.learn(
            int(total_timesteps),
            test_every,
            test_steps,
            None if out is None else os.fspath(out),
            callback,
            progress,
            fresh,
            save,
        )
        self.curve = [{"step": s, "scores": r, "mean": float(np.mean(r))} for s, r in points]
        return self

    def predict(
        self,
        obs: Any,
        formula: Union[str, Formula],
        info: Optional[dict] = None,
        compose: bool = True,
        env: Optional[gymnasium.Env] = None,
        rollouts: int = 20,
        depth: int = 4,
    ) -> Any:
        """The greedy action (an ``int``; for a ``Box`` action space an array of its
        shape and dtype, the actor's mean) for ``formula`` at ``obs`` (``info`` for
        the labels and the state where those read it). Progress the task as you step
        (``formula = formula.progress(labels)``) and ask again.

        A task or sub-task the model has learned runs on its own Q-function (once
        an episode is composed, it stays composed: a learned formula it reaches
        is planned for too, until :meth:`new_episode`). Any
        other co-safe formula over the model's propositions is run by
        **composition** (LPOPL models): the learned sub-tasks are options, and
        the plan (see :meth:`plan`) chooses one; it runs until the task moves,
        its own formula ends or the test step limit passes, then the next is
        chosen from where the agent is (so call ``predict`` once per step, and
        :meth:`new_episode` after a reset when a composed formula runs again).
        On a :class:`lpopl.CraftEnv` the exit models are exact (``info`` must
        hold ``info["state"]``); on any other environment they are estimated
        from ``rollouts`` runs per option in deep copies of ``env`` (the
        environment the agent acts in, in its current state; default: the
        model's ``env``), planning ``depth`` options ahead, over the labels
        its ``possible_labels`` lists if it has them (:class:`lpopl.ZonesEnv`
        does; else every set of the propositions). ``compose=False``:
        a formula without a Q-function raises ``KeyError``, as does one no plan
        satisfies without risk; a formula over other propositions, or not
        co-safe, raises :class:`lpopl.LtlError`. A model with a ``Box`` action
        space (SAC) composes the same way, each option's policy its actor's mean:
        a composed action is an array as above."""
        a = self._adapter
        # Without info, the default labels (info["labels"]) are empty: only HRL reads them.
        bits = a.bits(obs, info) if info is not None or a.custom_labels else 0
        features, index = a.features(obs), a.index(obs, info)
        action = None
        # An episode under composition goes on being planned when the task
        # reaches a formula the model has learned, as `lpopl eval --tasks` runs it.
        if not (compose and self._core.composing):
            try:
                action = self._core.predict(features, index, bits, str(formula))
            except KeyError:
                if not compose:
                    raise
        if action is None:
            if info is None and not a.custom_labels:
                raise ValueError(
                    "composition reads the labels of every step: pass info "
                    "(info['labels']) or build the model with labels="
                )
            craft, state, here, labels = self._compose_args(info, env)
            action = self._core.compose_predict(
                features, index, bits, str(formula), craft, state, here,
                int(rollouts), int(depth), labels,
            )
        if a._action_shape is not None:
            return np.asarray(action, dtype=a._action_dtype).reshape(a._action_shape)
        return action

    def new_episode(self) -> None:
        """Forgets the option that a composed :meth:`predict` has under way: call it
        after ``env.reset()`` when a composed formula is run again (on a
        :class:`lpopl.CraftEnv` a state the last action cannot lead to is noticed
        by itself; elsewhere the option would go on from the new start while the
        task state is the same)."""
        self._core.new_episode()

    @property
    def composing(self) -> bool:
        """Whether a composed :meth:`predict` has an option under way: the
        episode is then planned for until :meth:`new_episode`, formulas the model
        has learned included."""
        return self._core.composing

    def plan(
        self,
        formula: Union[str, Formula],
        obs: Any = None,
        info: Optional[dict] = None,
        env: Optional[gymnasium.Env] = None,
        rollouts: int = 20,
        depth: int = 4,
        seed: Optional[int] = None,
    ) -> "Plan":
        """The plan by which :meth:`predict` composes ``formula`` from the
        observation ``obs`` (with ``info``), as a :class:`Plan`: per task state
        it passes through, its formula, the allowed and the chosen options (the
        sub-tasks' formulas), and the planned value (the expected discounted
        reward ``γ^(t-1)``). Without ``obs``: from the start (the map's start on
        a :class:`lpopl.CraftEnv`; else a copy of ``env`` reset with ``seed``,
        default the model's seed). A formula the model covers has ``kind``
        ``"learned"``; one with no plan ``"none"`` with the task's edges no
        allowed option takes in ``missing``."""
        a = self._adapter
        base = self.env if env is None else env
        if obs is None:
            base = _copy_env(base)
            obs, info = base.reset(seed=self._core.seed if seed is None else int(seed))
        features, index = a.features(obs), a.index(obs, info)
        bits = a.bits(obs, info) if info is not None or a.custom_labels else 0
        craft, state, here, labels = self._compose_args(info, base)
        d = self._core.compose_plan(
            features, index, bits, str(formula), craft, state, here,
            int(rollouts), int(depth), labels,
        )
        d["states"] = [PlanState(**s) for s in d["states"]]
        return Plan(**d)

    def _compose_args(self, info: Optional[dict], env: Optional[gymnasium.Env]):
        """The craft core and world state (exact composition), the adapter
        around the environment to copy (rollouts), and the label bits its states
        can have when it says (its ``possible_labels``, as :class:`lpopl.ZonesEnv`
        has)."""
        base = self.env if env is None else env
        u = base.unwrapped
        craft = u._core if isinstance(u, CraftEnv) else None
        state = None
        if craft is not None and info is not None:
            state = info.get("state")
        possible = getattr(u, "possible_labels", None)
        labels = None if possible is None else [self._adapter.names_bits(n) for n in possible]
        return craft, state, self._adapter.around(base), labels


    def save(self, path: Union[str, os.PathLike]) -> None:
        """Writes the model into the folder ``path``: ``config.toml``, ``agent.bin``,
        network weights as safetensors and ``subtasks.json``, as
        ``lpopl train --save``."""
        self._core.save(os.fspath(path))

    @classmethod
    def load(
        cls,
        path: Union[str, os.PathLike],
        env: gymnasium.Env,
        labels: Optional[Labels] = None,
        state: Optional[State] = None,
        optimal: Optional[Sequence[Optional[int]]] = None,
        strict: bool = False,
        propositions: Optional[Sequence[str]] = None,
    ) -> "LPOPL":
        """A model saved in ``path`` (by :meth:`save` or ``learn(out=...,
        save=True)``), on ``env`` with the same ``labels``, ``state`` and
        ``propositions``."""
        from .run import load_run  # noqa: PLC0415

        self = cls.__new__(cls)
        learner = load_run(path).config.get("learner", "dqn")
        self._adapter = _make_adapter(env, labels, state, learner, strict, cls._algo)
        self._core = Model.load(
            os.fspath(path),
            self._adapter,
            None if optimal is None else list(optimal),
            _propositions(env, propositions),
        )
        if self._core.algo != cls._algo:
            raise ValueError(
                f"{os.fspath(path)} holds a {self._core.algo} model, not {cls._algo}: "
                f"load it with the class of that algorithm"
            )
        self.env = env
        return self

    @property
    def tasks(self) -> list[str]:
        """The tasks."""
        return self._core.tasks

    @property
    def subtasks(self) -> list[str]:
        """The sub-tasks (LPOPL learns one Q-function each)."""
        return self._core.subtasks

    @property
    def propositions(self) -> list[str]:
        """The propositions the tasks mention."""
        return self._core.propositions

    @property
    def config(self) -> str:
        """The resolved settings, as ``config.toml`` holds them."""
        return self._core.config_toml


@dataclass(frozen=True)
class PlanState:
    """One task state of a :class:`Plan`: its ``formula``, the options
    ``allowed`` there (options that may falsify the task are not) and those the
    plan ``chosen`` (each option named by its sub-task's formula; several when
    the plan chooses by where the agent is), and the planned ``value`` from the
    first world state the plan reaches it in (None for a learned task)."""

    formula: str
    allowed: list
    chosen: list
    value: Optional[float]


@dataclass(frozen=True)
class Plan:
    """The plan of :meth:`LPOPL.plan`.

    - ``kind``: ``"learned"`` (the model covers the formula: its own sub-tasks
      run), ``"composed"`` or ``"none"`` (no plan: ``states`` is empty and
      ``missing`` lists the task's edges ``from → to`` that no allowed option
      takes).
    - ``value``: the planned expected discounted reward from the start.
    - ``exact``: the exit models are exact (the craft world); else they are
      estimated from ``rollouts`` runs per option, planning ``depth`` options
      ahead (``exit_models`` estimated, ``rollouts_run`` runs so far).
    """

    formula: str
    kind: str
    exact: bool
    rollouts: Optional[int]
    depth: Optional[int]
    value: Optional[float]
    states: list
    missing: list
    exit_models: int
    rollouts_run: int

    def __bool__(self) -> bool:
        return self.kind != "none"

    @property
    def models(self) -> str:
        """How the exit models were obtained, in words."""
        if self.kind == "learned":
            return "none (learned)"
        if self.exact:
            return "exact"
        return f"estimated from {self.rollouts} rollouts per option (depth {self.depth})"

    def __str__(self) -> str:
        value = "-" if self.value is None else f"{self.value:.4f}"
        lines = [f"plan for {self.formula}: {self.kind}, value {value}, exit models {self.models}"]
        for s in self.states:
            lines.append(f"  {s.formula}: chosen {', '.join(s.chosen) or '-'} "
                         f"(allowed: {', '.join(s.allowed) or '-'})")
        for m in self.missing:
            lines.append(f"  missing: {m}")
        return "\n".join(lines)


class DQNL(LPOPL):
    """DQN-L: one Q-function per task over the product with its automaton, learned
    from its own episodes only. Takes the arguments of :class:`LPOPL`."""

    _algo = "dqn-l"


class SACL(LPOPL):
    """SAC-L, the analogue of DQN-L for ``Box`` actions: one soft actor-critic per
    task over the product with its automaton (a one-hot of the automaton state
    beside the features), learned from its own task's transitions only. The
    algorithm ``dqn-l`` with ``learner="sac"``; takes the arguments of
    :class:`LPOPL`."""

    _algo = "dqn-l"

    def __init__(self, env: gymnasium.Env, tasks: Sequence[Union[str, Formula]], **kwargs: Any) -> None:
        kwargs.setdefault("learner", "sac")
        super().__init__(env, tasks, **kwargs)


class HRLE(LPOPL):
    """HRL-E: an option per proposition (``F p``, learned off-policy from every
    transition) and a tabular meta-controller over (state, progressed task), which
    needs a state index (``state``, or a ``Discrete`` observation). Takes the
    arguments of :class:`LPOPL`."""

    _algo = "hrl-e"


class HRLL(LPOPL):
    """HRL-L: HRL-E offering only the options that progress the task. Takes the
    arguments of :class:`LPOPL`."""

    _algo = "hrl-l"


def _propositions(env: gymnasium.Env, given: Optional[Sequence[str]]) -> Optional[list[str]]:
    if given is not None:
        return [str(p) for p in given]
    own = getattr(env.unwrapped, "propositions", None)
    return None if own is None else [str(p) for p in own]


def _default_learner(env: gymnasium.Env) -> str:
    return "sac" if isinstance(getattr(env, "action_space", None), spaces.Box) else "dqn"


def _make_adapter(
    env: gymnasium.Env,
    labels: Optional[Labels],
    state: Optional[State],
    learner: str,
    strict: bool,
    algo: str,
) -> _Adapter:
    acts = getattr(env, "action_space", None)
    if not isinstance(acts, (spaces.Discrete, spaces.Box)):
        raise TypeError(
            f"the action space is {acts!r}: lpopl's learners take a Discrete action "
            "space (learner 'dqn' or 'tabular') or a Box (learner 'sac'); wrap the "
            "environment so that its actions are one of those"
        )
    if learner not in ("dqn", "shared-dqn", "tabular", "sac"):
        raise ValueError(
            f"learner {learner!r} is not one of 'dqn', 'shared-dqn', 'tabular', 'sac'"
        )
    if isinstance(acts, spaces.Box):
        if learner != "sac":
            raise ValueError(
                f"the action space is {acts!r}: the {learner} learner takes Discrete "
                "actions; use learner='sac'"
            )
        low = np.asarray(acts.low, dtype=np.float64)
        high = np.asarray(acts.high, dtype=np.float64)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError(
                f"the action space {acts!r} has infinite bounds: the sac learner scales "
                "its actions into a box of finite bounds; wrap the environment so "
                "that its action space has them (for example gymnasium's RescaleAction)"
            )
    elif learner == "sac":
        raise ValueError(
            f"the action space is {acts!r}: the sac learner takes a Box of actions; "
            "use learner='dqn' or 'tabular'"
        )
    space = env.observation_space
    discrete = isinstance(space, spaces.Discrete)
    if state is None and not discrete and (learner == "tabular" or algo.startswith("hrl")):
        who = "the tabular learner" if learner == "tabular" else "HRL's meta-controller"
        raise ValueError(
            f"{who} needs a state index: the observation space is {space!r}, not "
            "Discrete; pass state=callable(obs, info) -> int"
        )
    features = learner in ("dqn", "shared-dqn", "sac")
    if features:
        try:
            spaces.flatdim(space)
        except (NotImplementedError, TypeError, ValueError) as e:
            why = str(e) or f"gymnasium cannot flatten a {type(e).__name__.lower()} space"
            raise ValueError(
                f"the observation space {space!r} cannot be flattened into features "
                f"({why}); wrap the environment so that its observations are a Box, "
                "or a Dict/Tuple of Boxes and Discretes"
            ) from None
    return _Adapter(env, None, labels or _info_labels, state, features, strict)
