"""Run folders written by ``lpopl train``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ._lpopl import read_run


class Run:
    """A run folder written by ``lpopl train`` (finished or not).

    - ``path``: the folder (a ``pathlib.Path``).
    - ``config``: ``config.toml`` as a dict (the resolved configuration, every
      default spelled out).
    - ``summary``: ``summary.json`` as a dict, or None while the run is unfinished
      (``final_score``, ``steps_to_1``, ``steps``, ``steps_per_second``, ...).
    - ``curve``: ``curve.csv`` as a dict of column name to a float64 numpy array
      (``step``, each task's normalised reward, ``mean``); an empty cell is NaN, a
      row still being written is left out; empty before the first test.
    """

    def __init__(
        self,
        path: Path,
        config: dict[str, Any],
        summary: Optional[dict[str, Any]],
        curve: dict[str, np.ndarray],
    ) -> None:
        self.path = path
        self.config = config
        self.summary = summary
        self.curve = curve

    @property
    def done(self) -> bool:
        """Whether the run finished (``summary.json`` exists)."""
        return self.summary is not None

    def __repr__(self) -> str:
        rows = len(self.curve.get("step", ()))
        state = "done" if self.done else "unfinished"
        return f"Run({str(self.path)!r}, {state}, {rows} test points)"


def load_run(path: Union[str, os.PathLike]) -> Run:
    """Reads the run folder ``path`` (``config.toml``, ``summary.json``,
    ``curve.csv``), finished or not.

    Raises ``FileNotFoundError`` when ``path`` is not a folder or has no
    ``config.toml`` (not a run folder), ``ValueError`` naming the file when a file
    is malformed.
    """
    p = Path(os.fspath(path))
    config, summary, curve = read_run(p)
    return Run(p, config, summary, curve)


def train(**options: Any) -> Run:
    """Trains one agent as ``lpopl train`` does, writes its run folder, and returns
    it as a :class:`Run`.

    The options are those of ``lpopl train``, as keyword arguments (``None`` means
    not given):

    - ``algo`` (``"lpopl"``, ``"dqn-l"``, ``"hrl-e"``, ``"hrl-l"``), ``learner``
      (``"dqn"``, the paper's, or ``"tabular"``), ``tasks`` (a built-in set or a
      task file), ``map`` (0–9 or a map file), ``seed``, ``steps``,
      ``test_every``, ``checkpoint_every``, ``threads``, ``slip``, ``alpha``,
      ``q_init``, ``semantics`` (``"cosafe"``, the paper's, ``"ltlf"`` or
      ``"ltl"``, ``train.semantics``), ``automaton`` (with ``semantics="ltl"``:
      an HOA file or a list of them, tasks given as limit-deterministic Büchi
      automata, ``automata``): each sets one key of the configuration;
    - ``config``: a settings file (path) in the schema of ``config.toml``, or a
      dict of the same keys (``{"dqn": {"bank": {"hidden": [64, 64, 64]}}}``);
    - ``preset``: ``"paper"`` (the defaults) or ``"public-code"``;
    - ``set``: ``"KEY=VALUE"`` strings, as ``--set``;
    - ``out``: the run folder [default: ``runs/<tasks>/<algo>/map<m>/seed<s>``];
    - ``save`` (keep the agent), ``fresh`` (start afresh, overwriting a run with
      other settings), ``progress`` (a progress bar on stderr) [default: True].

    Layers, lowest first: the defaults, ``preset``, a ``config`` file, the options,
    then a ``config`` dict and ``set``. The same options give the same
    ``curve.csv`` as the CLI, bit for bit. Training runs without the interpreter
    lock; Ctrl-C stops it after the step under way, writes a checkpoint (the same
    call again resumes), and raises ``KeyboardInterrupt``. Bad settings raise
    ``ValueError`` naming the key; an unknown option raises ``TypeError``.
    """
    from ._lpopl import train as _train

    return load_run(_train(options))
