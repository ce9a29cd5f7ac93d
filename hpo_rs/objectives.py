"""The one definition of performance and of its direction.

A task objective (o_goal) is measured per evaluation episode by the environment's wrappers; an
`Objective` turns those per-episode values into one scalar: single = E[o_goal], multi =
E - sigma for maximised and E + sigma for minimised objectives (weights configurable; the
authors ran 0.5/0.5). Nothing else in `hpo_rs` knows which way is better.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


class Direction(enum.Enum):
    """Which way the task objective improves; declared by the environment's task objective."""

    MAXIMIZE = "maximize"
    MINIMIZE = "minimize"


@dataclass(frozen=True)
class Objective:
    """Scalarises o_goal over evaluation episodes; `direction` says whether higher is better."""

    direction: Direction
    mean_weight: float = 1.0
    std_weight: float = 0.0

    def __call__(self, o_goal: npt.ArrayLike) -> float:
        """Objective value of one policy.

        Args:
            o_goal: shape (n_episodes,), the task objective of each evaluation episode.

        Returns:
            mean_weight * E[o_goal] -/+ std_weight * sigma[o_goal] (population std), the
            penalty always pointing towards "worse".
        """
        values = np.asarray(o_goal, dtype=np.float64)
        if values.ndim != 1 or values.size == 0:
            raise ValueError(f"o_goal must be a non-empty 1-D array, got shape {values.shape}")
        mean, std = float(values.mean()), float(values.std())
        penalty = self.std_weight * std
        if self.direction is Direction.MAXIMIZE:
            return self.mean_weight * mean - penalty
        return self.mean_weight * mean + penalty

    def is_better(self, candidate: float, incumbent: float) -> bool:
        """Whether `candidate` strictly improves on `incumbent` in this objective's direction."""
        if self.direction is Direction.MAXIMIZE:
            return candidate > incumbent
        return candidate < incumbent
