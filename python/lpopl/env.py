"""The craft world as a Gymnasium environment."""

from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np
from gymnasium import spaces

from ._taskenv import TaskEnv
from ._lpopl import CraftCore, Formula

#: The actions, in the project's order: ``0`` up, ``1`` right, ``2`` down, ``3`` left.
ACTIONS = ("up", "right", "down", "left")

#: The side of a cell in an ``"rgb_array"`` frame, in pixels.
CELL_PIXELS = 16

#: The colour of each cell letter of the map syntax in an ``"rgb_array"`` frame:
#: ``" "`` floor, ``X`` wall, ``a``-``h`` the objects, ``s`` shelter.
COLOURS = {
    " ": (236, 236, 228),
    "X": (64, 64, 64),
    "a": (34, 120, 50),  # tree
    "b": (150, 90, 40),  # toolshed
    "c": (230, 140, 30),  # workbench
    "d": (140, 210, 90),  # grass
    "e": (120, 100, 150),  # factory
    "f": (170, 175, 185),  # iron
    "g": (240, 200, 20),  # gold
    "h": (60, 200, 220),  # gem
    "s": (160, 190, 240),  # shelter
}
#: The colour of the agent's square in an ``"rgb_array"`` frame.
AGENT_COLOUR = (200, 30, 30)


class CraftEnv(TaskEnv):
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
    - ``render_mode``: None, ``"ansi"`` (the map as text) or ``"rgb_array"`` (an
      image, :data:`CELL_PIXELS` pixels a cell, for Gymnasium's video recorders).
    - ``semantics``: how the tasks are read, ``"cosafe"`` (the paper's) or
      ``"ltlf"`` (finite traces; ``lpopl ... --semantics ltlf``): under LTLf the
      task becomes true on the first step at which the trace so far satisfies it,
      and false once no continuation can [default: ``"cosafe"``].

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
    (before any action), so ``info["formula"]`` at reset is already progressed; a task that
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

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        map: Union[int, str] = 0,
        task: Union[int, str, Formula, None] = 0,
        tasks: Union[str, Sequence[Union[str, Formula]]] = "sequence",
        clock: Optional[bool] = None,
        slip: float = 0.0,
        max_episode_steps: Optional[int] = None,
        render_mode: Optional[str] = None,
        semantics: str = "cosafe",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self._core = CraftCore(
            map, task, tasks, clock, float(slip), max_episode_steps, semantics
        )
        self.render_mode = render_mode
        self._board: Optional[np.ndarray] = None
        self.observation_space = spaces.Box(
            low=self._core.low, high=self._core.high, dtype=np.float32
        )
        self.action_space = spaces.Discrete(4)

    def render(self) -> Union[str, np.ndarray, None]:
        """With ``render_mode="ansi"``: the map as ``lpopl map show`` draws it, with
        the agent ``A`` where it is now, then the legend. With ``"rgb_array"``: a
        ``uint8`` image of shape ``(rows * CELL_PIXELS, cols * CELL_PIXELS, 3)``,
        each cell filled with its :data:`COLOURS`, the agent a red square inset in
        its cell, and everything at half brightness while ``is_night`` holds."""
        if self.render_mode == "ansi":
            return self._core.render()
        if self.render_mode == "rgb_array":
            return self._frame()
        return None

    def _frame(self) -> np.ndarray:
        if self._board is None:
            rows = [line.replace("A", " ") for line in self.map_text.splitlines()]
            width = max(len(line) for line in rows)
            grid = np.array(
                [[COLOURS.get(ch, COLOURS[" "]) for ch in line.ljust(width)] for line in rows],
                dtype=np.uint8,
            )
            self._board = grid.repeat(CELL_PIXELS, axis=0).repeat(CELL_PIXELS, axis=1)
        frame = self._board.copy()
        r, c = self.position
        inset = CELL_PIXELS // 5
        top, left = r * CELL_PIXELS + inset, c * CELL_PIXELS + inset
        side = CELL_PIXELS - 2 * inset
        frame[top : top + side, left : left + side] = AGENT_COLOUR
        if "is_night" in self.labels:
            frame //= 2
        return frame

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
    def objects(self) -> list[tuple[int, int, str]]:
        """The object cells ``(row, col, letter)``, row-major: the distance
        features, in order."""
        return self._core.objects

    @property
    def map_text(self) -> str:
        """The map in the file syntax."""
        return self._core.map_text
