"""What the built-in worlds' Gymnasium environments share: the episode's reset
and step through the native core, and the task's properties."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np

from ._lpopl import Formula


class TaskEnv(gymnasium.Env):
    """A Gymnasium environment over a native core (``self._core``) that holds the
    world and one co-safe LTL task progressed through the episode."""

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

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Takes ``action``; returns ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)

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
