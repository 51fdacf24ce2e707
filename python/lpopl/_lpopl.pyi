"""Type stubs of the native module ``lpopl._lpopl`` (re-exported by ``lpopl``)."""

import os
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

#: The names of the built-in task sets: ``("sequence", "interleaving", "safety")``.
TASK_SETS: tuple[str, ...]

Labels = Union[str, Iterable[str]]
"""A label: an iterable of proposition names, or a comma-separated string."""

class LtlError(ValueError):
    """A formula that does not parse, is not co-safe or names an unknown
    proposition. ``str(e)`` is the message with carets under the problem, as the
    CLI prints it."""

    position: tuple[int, int]
    """The byte span ``(start, end)`` of the problem in ``text``."""
    message: str
    """The one-line message, without the caret display."""
    text: str
    """The formula."""
    line: Optional[int]
    """The 1-based line in a task file, else None."""

class MapError(ValueError):
    """A craft map that cannot be read or is malformed, with the CLI's message
    (``origin:line:column: what is wrong``)."""

class Formula:
    """An LTL formula, simplified: co-safe, or LTLf with ``semantics="ltlf"``.

    ``Formula(text, props=None, semantics="cosafe")`` parses Spot's syntax as
    ``lpopl ltl parse --semantics ...`` does; with ``props`` any other proposition
    name is an error. ``str(f)`` is the
    simplified formula as the CLI prints it; ``==`` and ``hash`` are by the
    simplified formula, process-wide. Immutable, hashable, picklable.
    """

    def __init__(
        self, text: str, props: Optional[Labels] = None, semantics: Optional[str] = None
    ) -> None: ...
    @property
    def semantics(self) -> str:
        """``"cosafe"`` or ``"ltlf"``."""
    @property
    def props(self) -> frozenset[str]:
        """The propositions the formula mentions."""
    @property
    def is_true(self) -> bool:
        """Whether the formula is ``true``."""
    @property
    def is_false(self) -> bool:
        """Whether the formula is ``false``."""
    @property
    def size(self) -> int:
        """The number of nodes of the formula as a tree."""
    def progress(self, labels: Labels) -> Formula:
        """prog(labels, f): LTL progression over one label, as
        ``lpopl ltl progress``. A name the formula does not mention is simply not
        one of its props; a string that cannot name a proposition raises
        ``ValueError``."""
    def __eq__(self, other: object) -> bool: ...
    def __ne__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

class Check:
    """The verdict of :func:`check`, as ``lpopl ltl check --json``."""

    @property
    def status(self) -> str:
        """``"satisfied"``, ``"falsified"`` or ``"pending"``."""
    @property
    def step(self) -> Optional[int]:
        """The labels consumed when the formula became true or false; None when
        pending."""
    @property
    def formula(self) -> Formula:
        """The formula after the trace."""

def check(
    formula: Union[Formula, str],
    trace: Union[str, Iterable[Labels]],
    semantics: Optional[str] = None,
) -> Check:
    """Progresses ``formula`` through ``trace`` (a list of labels, or the CLI's
    ``"a;;b"``), stopping at the step that satisfies or falsifies it, as
    ``lpopl ltl check [--semantics ltlf]``."""

def task_set(spec: str, semantics: Optional[str] = None) -> list[Formula]:
    """The tasks of a built-in set (``"sequence"``, ``"interleaving"``,
    ``"safety"``) or of a task file."""

def task_names(spec: str) -> list[str]:
    """The short names of a set's tasks (``plank``, ``stick``, ...)."""

def subtasks(
    formulas: Union[str, Iterable[Union[Formula, str]]], semantics: Optional[str] = None
) -> list[Formula]:
    """Φ⁺, the sub-tasks of a task list, in the order of
    ``lpopl ltl subtasks --json``."""

MapSpec = Union[int, str, os.PathLike[str]]
Tasks = Union[str, os.PathLike[str], Sequence[Union[Formula, str]]]

def optimal_steps(
    map: MapSpec,
    tasks: Tasks,
    slip: float = 0.0,
    clock: Optional[bool] = None,
    semantics: Optional[str] = None,
) -> list[Optional[int]]:
    """The fewest steps that satisfy each task on a craft map (None where none
    does), as ``lpopl optimal --json``. ``clock`` defaults to on iff a task mentions
    ``is_night``."""

def optimal_values(
    map: MapSpec,
    tasks: Tasks,
    gamma: float = 0.9,
    slip: float = 0.0,
    clock: Optional[bool] = None,
    semantics: Optional[str] = None,
) -> list[float]:
    """The optimal discounted value of each task on a craft map, as
    ``lpopl optimal --json``'s ``value`` (``gamma`` 0.9, the paper's)."""

def train(options: dict[str, Any]) -> str:
    """Trains one run from the options of ``lpopl train``; use :func:`lpopl.train`."""

def read_run(
    path: Union[str, os.PathLike[str]],
) -> tuple[dict[str, Any], Optional[dict[str, Any]], dict[str, npt.NDArray[np.float64]]]:
    """``(config, summary, curve)`` of a run folder; use :func:`lpopl.load_run`."""

class CraftCore:
    """The native core of :class:`lpopl.CraftEnv`; use that class."""

    def __init__(
        self,
        map: MapSpec,
        task: Union[None, int, str, Formula],
        tasks: Tasks,
        clock: Optional[bool],
        slip: float,
        max_episode_steps: Optional[int],
        semantics: Optional[str] = None,
    ) -> None: ...
    def reset(
        self, seed: int, task: Union[None, int, str, Formula] = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: int
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> str: ...
    low: npt.NDArray[np.float32]
    high: npt.NDArray[np.float32]
    task: Formula
    tasks: list[Formula]
    formula: Formula
    labels: frozenset[str]
    position: tuple[int, int]
    hour: Optional[int]
    clock: bool
    slip: float
    steps: int
    max_episode_steps: Optional[int]
    objects: list[tuple[int, int, str]]
    propositions: list[str]
    map_text: str

class ZonesCore:
    """The native core of :class:`lpopl.ZonesEnv`; use that class."""

    def __init__(
        self,
        layout: Union[int, str, os.PathLike[str]],
        task: Union[None, int, str, Formula],
        tasks: Tasks,
        max_episode_steps: Optional[int],
        semantics: Optional[str] = None,
        observation: Optional[str] = None,
    ) -> None: ...
    def reset(
        self, seed: int, task: Union[None, int, str, Formula] = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: Any
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> str: ...
    low: npt.NDArray[np.float32]
    high: npt.NDArray[np.float32]
    task: Formula
    tasks: list[Formula]
    formula: Formula
    labels: frozenset[str]
    position: tuple[float, float]
    velocity: tuple[float, float]
    start: tuple[float, float]
    possible_labels: list[list[str]]
    zones: list[tuple[str, float, float, float]]
    steps: int
    max_episode_steps: Optional[int]
    propositions: list[str]
    layout_text: str
    fixed_layout: bool
    observation: str

#: The fill of each letter's cells, ``a`` to ``l`` (the Rust ``letter::COLOURS``).
LETTER_COLOURS: list[str]
#: The letter world's actions, in index order: ``up``, ``down``, ``left``, ``right``.
LETTER_ACTIONS: list[str]
#: The step on which the letter world truncates an episode: 75.
LETTER_TIME_LIMIT: int
#: The number of the letter world's features: ``7 * 7 * 13 = 637``.
LETTER_NUM_FEATURES: int

class LetterCore:
    """The native core of :class:`lpopl.LetterEnv`; use that class."""

    def __init__(
        self,
        layout: Optional[str],
        task: Union[None, int, str, Formula],
        tasks: Tasks,
        max_episode_steps: Optional[int],
        semantics: Optional[str] = None,
    ) -> None: ...
    def reset(
        self, seed: int, task: Union[None, int, str, Formula] = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: int
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def render(self) -> str: ...
    def optimal_path(self) -> Optional[list[int]]: ...
    task: Formula
    tasks: list[Formula]
    formula: Formula
    labels: frozenset[str]
    position: tuple[int, int]
    steps: int
    max_episode_steps: Optional[int]
    fixed_layout: bool
    propositions: list[str]
    layout_text: str

class EnvError(RuntimeError):
    """An exception raised inside the user's environment (or its ``labels`` /
    ``state`` callables) while lpopl trained or tested on it; ``__cause__`` is the
    original exception."""

class Model:
    """The native core of :class:`lpopl.LPOPL` and the baselines; use those."""

    def __init__(
        self,
        adapter: Any,
        algo: str,
        tasks: list[str],
        learner: str,
        seed: int,
        config: Union[None, dict[str, Any], str, os.PathLike[str]] = None,
        optimal: Optional[list[Optional[int]]] = None,
        propositions: Optional[list[str]] = None,
        semantics: Optional[str] = None,
    ) -> None: ...
    def learn(
        self,
        total_timesteps: int,
        test_every: Optional[int] = None,
        test_steps: Optional[int] = None,
        out: Optional[str] = None,
        callback: Optional[Any] = None,
        progress: bool = True,
        fresh: bool = False,
        save: bool = False,
    ) -> list[tuple[int, list[float]]]: ...
    def predict(
        self,
        features: Optional[npt.NDArray[np.float32]],
        state: int,
        bits: int,
        formula: str,
    ) -> Union[int, npt.NDArray[np.float32]]: ...
    def compose_predict(
        self,
        features: Optional[npt.NDArray[np.float32]],
        state: int,
        bits: int,
        formula: str,
        craft: Optional[CraftCore] = None,
        craft_state: Optional[int] = None,
        here: Any = None,
        rollouts: int = 20,
        depth: int = 4,
        labels: Optional[list[int]] = None,
    ) -> Union[int, npt.NDArray[np.float32]]: ...
    def compose_plan(
        self,
        features: Optional[npt.NDArray[np.float32]],
        state: int,
        bits: int,
        formula: str,
        craft: Optional[CraftCore] = None,
        craft_state: Optional[int] = None,
        here: Any = None,
        rollouts: int = 20,
        depth: int = 4,
        labels: Optional[list[int]] = None,
    ) -> dict[str, Any]: ...
    def new_episode(self) -> None: ...
    @property
    def composing(self) -> bool: ...
    def save(self, dir: str) -> None: ...
    @staticmethod
    def load(
        dir: str,
        adapter: Any,
        optimal: Optional[list[Optional[int]]] = None,
        propositions: Optional[list[str]] = None,
    ) -> Model: ...
    algo: str
    learner: str
    config_toml: str
    tasks: list[str]
    propositions: list[str]
    subtasks: list[str]
    needs_features: bool
    seed: int
