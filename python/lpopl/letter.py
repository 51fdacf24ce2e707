"""The letter world as a Gymnasium environment."""

from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np
from gymnasium import spaces

from ._lpopl import (
    LETTER_ACTIONS,
    LETTER_COLOURS,
    LETTER_NUM_FEATURES,
    LETTER_TIME_LIMIT,
    Formula,
    LetterCore,
)
from ._taskenv import TaskEnv

#: The letters, in proposition order (feature channels 0-11).
LETTERS = tuple("abcdefghijkl")

#: The actions, in the Rust library's order: ``0`` up, ``1`` down, ``2`` left,
#: ``3`` right.
ACTIONS = tuple(LETTER_ACTIONS)

#: The side of the grid: 7 cells.
SIZE = 7

#: The number of feature channels: the twelve letters, then the agent (12).
CHANNELS = len(LETTERS) + 1

#: The step on which the world truncates an episode (75).
TIME_LIMIT = LETTER_TIME_LIMIT

#: The side of a cell in an ``"rgb_array"`` frame, in pixels.
CELL_PIXELS = 16


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    h = hex_colour.lstrip("#")
    return (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16))


#: The colour of each letter's cells in an ``"rgb_array"`` frame: the Rust
#: library's ``COLOURS`` (the SVG drawing's fills), as RGB.
COLOURS = {letter: _rgb(c) for letter, c in zip(LETTERS, LETTER_COLOURS)}
#: The colour of an empty cell in an ``"rgb_array"`` frame.
EMPTY_COLOUR = (245, 245, 245)
#: The colour of the agent's square in an ``"rgb_array"`` frame.
AGENT_COLOUR = (33, 33, 33)


class LetterEnv(TaskEnv):
    """The letter world, the discrete benchmark of LTL2Action and DeepLTL, with one
    co-safe LTL task over the letters (the Rust library's ``lpopl::env::letter``).

    ## Description
    A 7x7 grid whose edges wrap (a torus) holds twelve letters ``a``-``l``, each
    on two cells; the other 25 cells are empty. Standing on a letter's cell makes
    its proposition true (letters are never consumed). The task says which letters
    to step on, in which order, and which to avoid; it is progressed over the
    label of every state the agent visits.

    ## Arguments
    - ``task``: an index into ``tasks``, a formula string over the letters or a
      :class:`Formula` [default: ``"F a"``]; or None, no task of its own (never
      terminates, reward 0).
    - ``layout``: ``"random"`` or None, a new layout at every reset, drawn from the
      reset's seed (the Rust ``Layout::random``: every letter reachable from the
      start without stepping on another); ``"random:SEED"``, the layout of
      ``SEED`` for every episode; or a layout in the text format, seven rows of
      seven characters (``.`` empty, ``a``-``l`` a letter; the start cell, the
      first, must be ``.``; any number of letters), for every episode. A malformed
      layout raises :class:`lpopl.MapError` [default: ``"random"``].
    - ``tasks``: a task file (such as the repository's ``tasks/letter-bench.ltl``)
      or a list of formulas [default: None, the set of ``task`` alone when it is a
      formula, the twelve ``F a``, ..., ``F l`` when it is None; an index as
      ``task`` needs ``tasks``, else ``ValueError``].
    - ``max_episode_steps``: truncate episodes after this many steps [default:
      :data:`TIME_LIMIT`, 75, the benchmark's horizon; None: no limit].
      ``gymnasium.make("lpopl/Letter-v0")`` adds Gymnasium's ``TimeLimit`` of the
      same 75 steps.
    - ``render_mode``: None, ``"ansi"`` (the layout as text) or ``"rgb_array"``
      (an image, :data:`CELL_PIXELS` pixels a cell).
    - ``semantics``: ``"cosafe"`` or ``"ltlf"``, as for :class:`CraftEnv`
      [default: ``"cosafe"``].

    ## Actions
    ``Discrete(4)``: 0 up, 1 down, 2 left, 3 right (:data:`ACTIONS`); up is
    row - 1. Moves wrap at the edges (up from row 0 goes to row 6).

    ## Observation
    ``Box(0, 1, (637,), float32)``: exactly the Rust ``Env::features``, so that a
    learner sees through Python what it sees in ``lpopl train``. A one-hot picture
    of the grid centred on the agent, channel-major: feature
    ``channel * 49 + row * 7 + col`` is 1 when view cell ``(row, col)`` holds
    ``channel``. Channels 0-11 are the letters ``a``-``l``, channel 12 the agent,
    always at the centre ``(3, 3)``. View cell ``(row, col)`` shows grid cell
    ``((r + row - 3) % 7, (c + col - 3) % 7)`` for the agent on ``(r, c)``.
    ``obs.reshape(13, 7, 7)`` gives ``[channel, row, col]``;
    ``np.moveaxis(obs.reshape(13, 7, 7), 0, -1)`` a ``(7, 7, 13)`` image.

    ## Starting state
    The agent on cell ``(0, 0)``, which holds no letter. The start's (empty) label
    is progressed before any action.

    ## Reward
    1.0 on the step where the task becomes true, else 0.0.

    ## Episode end
    ``terminated`` when the task becomes true or false; ``truncated`` on step
    ``max_episode_steps`` (75) otherwise.

    ## Info
    ``info["labels"]``: the frozenset of the letter under the agent (or empty);
    ``info["formula"]``: the progressed task, a :class:`Formula`;
    ``info["state"]``: the agent's cell ``row * 7 + col``, meaningful within one
    layout only.

    ## Seeding
    ``reset(seed=s)`` seeds ``self.np_random``; each reset draws the world's seed
    from it, which with a random layout decides the layout, so the same seed gives
    the same layout and episodes bit for bit.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        task: Union[int, str, Formula, None] = "F a",
        layout: Optional[str] = "random",
        tasks: Union[str, Sequence[Union[str, Formula]], None] = None,
        max_episode_steps: Optional[int] = TIME_LIMIT,
        render_mode: Optional[str] = None,
        semantics: str = "cosafe",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        if tasks is None:
            if isinstance(task, (str, Formula)):
                tasks = [task]
            elif task is None:
                tasks = [f"F {letter}" for letter in LETTERS]
            else:
                raise ValueError(
                    f"task {task!r} is an index into tasks, and no tasks are given"
                )
        self._core = LetterCore(layout, task, tasks, max_episode_steps, semantics)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(
            low=0.0, high=1.0, shape=(LETTER_NUM_FEATURES,), dtype=np.float32
        )
        self.action_space = spaces.Discrete(4)

    def render(self) -> Union[str, np.ndarray, None]:
        """With ``render_mode="ansi"``: the layout in its text format, the agent
        ``A`` where it is now (hiding a letter under it). With ``"rgb_array"``: a
        ``uint8`` image of shape ``(7 * CELL_PIXELS, 7 * CELL_PIXELS, 3)``, each
        letter cell filled with its :data:`COLOURS`, empty cells
        :data:`EMPTY_COLOUR`, the agent a dark square inset in its cell."""
        if self.render_mode == "ansi":
            return self._core.render()
        if self.render_mode == "rgb_array":
            return self._frame()
        return None

    def _frame(self) -> np.ndarray:
        rows = self.layout_text.splitlines()
        grid = np.array(
            [[COLOURS.get(ch, EMPTY_COLOUR) for ch in line] for line in rows],
            dtype=np.uint8,
        )
        frame = grid.repeat(CELL_PIXELS, axis=0).repeat(CELL_PIXELS, axis=1)
        r, c = self.position
        inset = CELL_PIXELS // 4
        top, left = r * CELL_PIXELS + inset, c * CELL_PIXELS + inset
        side = CELL_PIXELS - 2 * inset
        frame[top : top + side, left : left + side] = AGENT_COLOUR
        return frame

    def optimal_path(self) -> Optional[list[int]]:
        """A shortest sequence of actions that satisfies the episode's task
        (:attr:`task`, before progression) from the start of the current layout
        (that of the last reset, or the fixed one), by breadth-first search over
        cells x automaton states (the Rust ``optimal_path``): of the shortest, the
        first found trying the actions in index order. ``[]`` when the start
        satisfies the task, None when no sequence does."""
        return self._core.optimal_path()

    def optimal_steps(self) -> Optional[int]:
        """The fewest steps that satisfy the episode's task from the start of the
        current layout: the length of :meth:`optimal_path` (None when no sequence
        of actions does). It ignores the step limit."""
        path = self._core.optimal_path()
        return None if path is None else len(path)

    @property
    def position(self) -> tuple[int, int]:
        """The agent's ``(row, col)``."""
        return self._core.position

    @property
    def fixed_layout(self) -> bool:
        """Whether the layout is the same at every episode."""
        return self._core.fixed_layout

    @property
    def layout_text(self) -> str:
        """The current layout in the text format (seven lines, without the
        agent): with a random layout, the last reset's."""
        return self._core.layout_text
