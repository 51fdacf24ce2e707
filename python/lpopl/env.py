"""The craft world as a Gymnasium environment."""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from ._lpopl import CraftCore, Formula

#: The actions, in the project's order: ``0`` up, ``1`` right, ``2`` down, ``3`` left.
ACTIONS = ("up", "right", "down", "left")


class CraftEnv(gymnasium.Env):
    """The paper's Minecraft-like craft world with one co-safe LTL task.

    ## Description
    A grid enclosed by walls holds objects (trees, toolsheds, workbenches, grass,
    factories, iron, gold, gems) and shelter cells. Standing on an object's cell
    makes its proposition true (objects are never consumed); with the clock on,
    ``is_night`` holds at night (hour < 5 or hour > 21). The task, a co-safe LTL
    formula over those propositions, is progressed over the label of every state
    the agent visits (the Rust library's ``lpopl::env::craft``).

    ## Arguments
    - ``map``: ``0``-``9`` (the paper's maps; 0-4 random, 5-9 adversarial) or a map
      file [default: 0].
    - ``task``: an index into ``tasks``, a formula string (craft propositions or
      their one-letter aliases ``a``-``h``, ``s``) or a :class:`Formula`
      [default: 0, the set's first task]; or None, no task of its own (the
      episode never terminates and the reward is 0: for :class:`lpopl.LPOPL`,
      whose tasks give the reward). The environment's formulas name the
      propositions in full (``F (got_wood & F used_toolshed)``).
    - ``tasks``: a task set's name (``"sequence"``, ``"interleaving"``,
      ``"safety"``), a task file, or a list of formulas [default: ``"sequence"``].
    - ``clock``: run the day/night clock [default: None, on iff the task mentions
      ``is_night``].
    - ``slip``: the probability that one of the other three actions (uniformly)
      happens instead [default: 0.0, deterministic as in the paper].
    - ``max_episode_steps``: truncate episodes after this many steps [default:
      None, no limit: like the paper's training episodes, an episode ends only when
      the task becomes true or false]. ``gymnasium.make("lpopl/Craft-v0")`` adds
      Gymnasium's ``TimeLimit`` of 100 steps instead, the paper's test episodes.
    - ``render_mode``: None or ``"ansi"``.

    ## Actions
    ``Discrete(4)``: 0 up, 1 right, 2 down, 3 left. Moving into a wall leaves the
    agent in place.

    ## Observation
    ``Box(float32)``, the features of the Rust ``Env::features``: the Manhattan
    distance from the agent to every object cell (shelter cells included) in
    row-major order (see :attr:`objects`); with the clock, one more, the hours until
    sunset ``1 + 21 - hour`` when ``4 <= hour <= 21``, else 0. The bounds are the
    exact ranges over the cells the agent can reach.

    ## Starting state
    The map's ``A`` cell at hour 12. The initial state's label is progressed too
    (SPEC §2), so ``info["formula"]`` at reset is already progressed; a task that
    the start satisfies is ``true`` at reset (its next step gives reward 0 and
    ``terminated``).

    ## Reward
    1.0 on the step where the task becomes true, else 0.0.

    ## Episode end
    ``terminated`` when the task becomes true or false; ``truncated`` after
    ``max_episode_steps`` steps.

    ## Info
    ``info["labels"]``: the frozenset of propositions true in the new state;
    ``info["formula"]``: the progressed task, a :class:`Formula`;
    ``info["state"]``: the state's dense index (cell, and hour with the clock), as
    the Rust environment numbers it.

    ## Seeding
    ``reset(seed=s)`` seeds ``self.np_random``; each reset draws the seed of the
    slip generator from it, so the same seed gives the same episodes.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        map: Union[int, str] = 0,
        task: Union[int, str, Formula, None] = 0,
        tasks: Union[str, Sequence[Union[str, Formula]]] = "sequence",
        clock: Optional[bool] = None,
        slip: float = 0.0,
        max_episode_steps: Optional[int] = None,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self._core = CraftCore(map, task, tasks, clock, float(slip), max_episode_steps)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(
            low=self._core.low, high=self._core.high, dtype=np.float32
        )
        self.action_space = spaces.Discrete(4)

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode; returns ``(obs, info)``.

        ``options={"task": t}`` switches the task first (an index into ``tasks``, a
        formula string or a :class:`Formula`).
        """
        super().reset(seed=seed)
        task = None if options is None else options.get("task")
        episode_seed = int(self.np_random.integers(0, 2**63))
        return self._core.reset(episode_seed, task)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Takes ``action``; returns ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)

    def render(self) -> Optional[str]:
        """With ``render_mode="ansi"``: the map as ``lpopl map show`` draws it, with
        the agent ``A`` where it is now, then the legend."""
        if self.render_mode == "ansi":
            return self._core.render()
        return None

    @property
    def task(self) -> Formula:
        """The episode's task, before progression."""
        return self._core.task

    @property
    def tasks(self) -> list[Formula]:
        """The task set."""
        return self._core.tasks

    @property
    def formula(self) -> Formula:
        """The task progressed through the episode so far."""
        return self._core.formula

    @property
    def labels(self) -> frozenset[str]:
        """The propositions true in the current state."""
        return self._core.labels

    @property
    def position(self) -> tuple[int, int]:
        """The agent's ``(row, col)``."""
        return self._core.position

    @property
    def hour(self) -> Optional[int]:
        """The hour (0-23) with the clock on, else None."""
        return self._core.hour

    @property
    def clock(self) -> bool:
        """Whether the day/night clock runs."""
        return self._core.clock

    @property
    def slip(self) -> float:
        """The slip probability."""
        return self._core.slip

    @property
    def max_episode_steps(self) -> Optional[int]:
        """The step limit of an episode (None: no limit)."""
        return self._core.max_episode_steps

    @property
    def elapsed_steps(self) -> int:
        """The steps taken in the current episode."""
        return self._core.steps

    @property
    def propositions(self) -> list[str]:
        """The world's propositions in the Rust library's order (the order
        :class:`lpopl.LPOPL` numbers them in, so that a run through Python matches
        ``lpopl train``)."""
        return self._core.propositions

    @property
    def objects(self) -> list[tuple[int, int, str]]:
        """The object cells ``(row, col, letter)``, row-major: the distance
        features, in order."""
        return self._core.objects

    @property
    def map_text(self) -> str:
        """The map in the file syntax."""
        return self._core.map_text
