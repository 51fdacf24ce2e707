"""The zones world as a Gymnasium environment."""

from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np
from gymnasium import spaces

from ._taskenv import TaskEnv
from ._lpopl import Formula, ZonesCore

#: The colours of the zones, in proposition order.
COLOURS = ("red", "green", "blue", "yellow")


class ZonesEnv(TaskEnv):
    """A point robot on a bounded plane among coloured circular zones, with one
    co-safe LTL task over the colours (the Rust library's ``lpopl::env::zones``).

    ## Description
    The plane is the square ``[-1, 1] x [-1, 1]`` (``x`` right, ``y`` up), enclosed
    by walls. Circular zones, each ``red``, ``green``, ``blue`` or ``yellow``, lie
    on it; the propositions true in a state are the colours of the zones the robot
    is inside. The task says which zones to reach, in which order, and which to
    avoid; it is progressed over the label of every state the robot visits.

    ## Arguments
    - ``layout``: ``"random"`` (a new layout at every reset, drawn from the reset's
      seed: the field's eight zones, two of each colour, scaled to this plane, the
      Rust ``Layout::field``), or one layout for every episode: ``0``-``3`` (the
      built-in layouts), ``"random:SEED"`` (a random layout: two zones of each
      colour, radii 0.15-0.25), ``"field:SEED"`` (the layout ``"random"`` draws
      for the seed ``SEED``) or a layout file [default: 0].
    - ``observation``: how the features show the zones: ``"layout"`` (each zone's
      offset in the layout's order; refused with ``layout="random"``),
      ``"sorted"`` (each colour's zones by distance, nearest first) or
      ``"lidar"`` (16 direction bins a colour) [default: None, ``"layout"`` on a
      fixed layout, ``"lidar"`` with ``layout="random"``].
    - ``task``: an index into ``tasks``, a formula string (colour names or their
      aliases ``r``, ``g``, ``b``, ``y``) or a :class:`Formula` [default: 0]; or
      None, no task of its own (never terminates, reward 0).
    - ``tasks``: a task set's name (``"zones-sequence"``,
      ``"zones-interleaving"``, ``"zones-avoidance"``), a task file, or a list of
      formulas [default: ``"zones-sequence"``].
    - ``max_episode_steps``: truncate episodes after this many steps [default:
      None, no limit]. ``gymnasium.make("lpopl/Zones-v0")`` adds Gymnasium's
      ``TimeLimit`` of 100 steps instead.
    - ``render_mode``: None or ``"ansi"`` (the layout as text).
    - ``semantics``: ``"cosafe"`` or ``"ltlf"``, as for :class:`CraftEnv`
      [default: ``"cosafe"``].

    ## Actions
    ``Box(-1, 1, (2,), float32)``: a velocity command in units of the top speed
    (0.1 plane units a step). A command longer than 1 is scaled to length 1;
    components outside ``[-1, 1]`` are clamped. A NaN or infinite component, or
    an action of another shape, raises ``ValueError``.

    ## Dynamics
    Each step the velocity moves three quarters of the way to the command, then
    the position moves by the velocity; a wall stops the robot (that velocity
    component becomes 0). No noise.

    ## Observation
    ``Box(float32)``: the position ``x, y``, the velocity over the top speed (both
    in ``[-1, 1]``), then the zones. With ``observation="layout"`` (``4 + 2 *
    len(zones)`` numbers), for each zone of :attr:`zones` in order the offset of
    its centre from the robot (``cx - x, cy - y``); with ``"sorted"`` (as many),
    for each colour in the order of :attr:`propositions` its zones' offsets,
    nearest first; with ``"lidar"`` (``4 + 64``), for each colour 16 bins of
    direction (bin ``k`` the angles ``[k, k + 1) * 2 pi / 16`` from the ``x``
    axis), each ``1 - d / (2 sqrt 2)`` for the nearest of the colour's zone
    centres there at distance ``d``, else 0. ``"sorted"`` and ``"lidar"`` are the
    same for any order of the zones. The bounds are exact (with a random layout,
    over every layout).

    ## Starting state
    The layout's start, at rest (with ``layout="random"``, the start of the
    reset's layout). The start's label is progressed before any action.

    ## Reward
    1.0 on the step where the task becomes true, else 0.0.

    ## Episode end
    ``terminated`` when the task becomes true or false; ``truncated`` after
    ``max_episode_steps`` steps.

    ## Info
    ``info["labels"]``: the frozenset of the colours the robot is in;
    ``info["formula"]``: the progressed task, a :class:`Formula`.

    ## Seeding
    ``reset(seed=s)`` seeds ``self.np_random``; each reset draws the world's seed
    from it, which with ``layout="random"`` decides the layout, so the same seed
    gives the same layout and episodes bit for bit. On a fixed layout the world
    has no randomness: every episode from the same actions is the same.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 10}

    def __init__(
        self,
        layout: Union[int, str] = 0,
        task: Union[int, str, Formula, None] = 0,
        tasks: Union[str, Sequence[Union[str, Formula]]] = "zones-sequence",
        max_episode_steps: Optional[int] = None,
        render_mode: Optional[str] = None,
        semantics: str = "cosafe",
        observation: Optional[str] = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self._core = ZonesCore(
            layout, task, tasks, max_episode_steps, semantics, observation
        )
        self.render_mode = render_mode
        self.observation_space = spaces.Box(
            low=self._core.low, high=self._core.high, dtype=np.float32
        )
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)

    def render(self) -> Optional[str]:
        """With ``render_mode="ansi"``: the layout as text, ``y`` up, each character
        the colour letter of the point at its centre (``.`` outside the zones, ``+``
        where zones of several colours overlap), ``A`` the robot."""
        if self.render_mode == "ansi":
            return self._core.render()
        return None

    @property
    def position(self) -> tuple[float, float]:
        """The robot's ``(x, y)``."""
        return self._core.position

    @property
    def velocity(self) -> tuple[float, float]:
        """The robot's velocity ``(vx, vy)``, in plane units a step."""
        return self._core.velocity

    @property
    def start(self) -> tuple[float, float]:
        """The robot's start ``(x, y)``."""
        return self._core.start

    @property
    def zones(self) -> list[tuple[str, float, float, float]]:
        """The zones ``(colour, x, y, radius)`` of the current layout, in the
        layout's order (the order of the offset features with
        ``observation="layout"``)."""
        return self._core.zones

    @property
    def possible_labels(self) -> list[frozenset[str]]:
        """Every label a state of the current layout can have: the empty label
        and each colour of the layout alone, or, where zones overlap, every set
        of its colours. Composition by rollouts (:meth:`lpopl.LPOPL.predict`)
        plans over these labels only."""
        return [frozenset(names) for names in self._core.possible_labels]

    @property
    def layout_text(self) -> str:
        """The current layout in the file syntax (with a random layout, the last
        reset's)."""
        return self._core.layout_text

    @property
    def fixed_layout(self) -> bool:
        """Whether the layout is the same at every episode."""
        return self._core.fixed_layout

    @property
    def observation(self) -> str:
        """How the features show the zones: ``"layout"``, ``"sorted"`` or
        ``"lidar"``."""
        return self._core.observation
