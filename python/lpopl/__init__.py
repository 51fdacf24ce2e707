"""lpopl: co-safe LTL tasks for reinforcement learning (LPOPL, AAMAS 2018).

Python bindings of the Rust library ``lpopl``:

- :class:`Formula`, :func:`check`, :func:`subtasks`, :func:`task_set`: parse,
  progress and check co-safe LTL formulas, extract the sub-tasks of a task set
  (the same results as ``lpopl ltl parse|progress|check|subtasks``);
- :class:`CraftEnv`: the paper's craft world as a Gymnasium environment, also
  registered as ``lpopl/Craft-v0`` for ``gymnasium.make``;
- :class:`ZonesEnv`: the continuous zones world (a point robot among coloured
  zones, ``Box`` actions), registered as ``lpopl/Zones-v0``;
- :func:`optimal_steps`, :func:`optimal_values`: exact optimal step counts and
  values of tasks on a map (``lpopl optimal``);
- :func:`train`: one training run, as ``lpopl train``, with its run folder;
- :class:`LPOPL`, :class:`DQNL`, :class:`SACL`, :class:`HRLE`, :class:`HRLL`:
  the learners on any Gymnasium environment with a labelling function (``Box``
  actions with ``learner="sac"``: LPOPL-SAC and SAC-L) (``learn``, ``predict``,
  ``save``, ``load``); an exception inside the environment raises
  :class:`EnvError`;
- :func:`load_run`: a run folder written by ``lpopl train`` as Python objects.

Errors in formulas raise :class:`LtlError` and in maps :class:`MapError`, both
subclasses of ``ValueError`` carrying the CLI's message.
"""

from ._lpopl import (
    TASK_SETS,
    Check,
    Formula,
    LtlError,
    MapError,
    __version__,
    check,
    optimal_steps,
    optimal_values,
    subtasks,
    task_names,
    task_set,
)
from .env import ACTIONS, CraftEnv
from .letter import LetterEnv
from .model import DQNL, HRLE, HRLL, LPOPL, SACL, EnvError, Plan, PlanState
from .run import Run, load_run, train
from .zones import ZonesEnv

__all__ = [
    "ACTIONS",
    "TASK_SETS",
    "Check",
    "CraftEnv",
    "DQNL",
    "EnvError",
    "Formula",
    "HRLE",
    "HRLL",
    "LPOPL",
    "LetterEnv",
    "LtlError",
    "MapError",
    "Plan",
    "PlanState",
    "Run",
    "SACL",
    "__version__",
    "check",
    "load_run",
    "optimal_steps",
    "optimal_values",
    "subtasks",
    "task_names",
    "task_set",
    "train",
    "ZonesEnv",
]


def _register() -> None:
    import gymnasium

    if "lpopl/Craft-v0" not in gymnasium.registry:
        gymnasium.register(
            id="lpopl/Craft-v0",
            entry_point="lpopl.env:CraftEnv",
            # The paper's test episodes: at most n_max = 100 steps.
            max_episode_steps=100,
        )
    if "lpopl/Zones-v0" not in gymnasium.registry:
        gymnasium.register(
            id="lpopl/Zones-v0",
            entry_point="lpopl.zones:ZonesEnv",
            max_episode_steps=100,
        )
    if "lpopl/Letter-v0" not in gymnasium.registry:
        gymnasium.register(
            id="lpopl/Letter-v0",
            entry_point="lpopl.letter:LetterEnv",
            # The benchmark's horizon, the world's own limit too.
            max_episode_steps=75,
        )


_register()
del _register
