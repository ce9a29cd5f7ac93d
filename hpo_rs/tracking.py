"""Experiment tracking, off by default: `logger=tensorboard` writes event files in the job dir.

One small protocol, `Tracker.scalars(step, values)`, that every trainer feeds: the periodic
evaluations (o_goal, default-shaped return, the objective), and what the libraries report
while training (SB3's `train/*` losses and `rollout/*` episode returns through its own logger;
Brax's `training/*` metrics through `progress_fn`). Steps are env steps. Writing uses
tensorboardX (a Brax dependency); reading back, TensorBoard's `EventAccumulator`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from stable_baselines3.common.logger import KVWriter, Logger

from hpo_rs.algos.base import EvalPoint, ScalarSink

TRACKERS = ("none", "tensorboard")


class Tracker(ScalarSink, Protocol):
    """Where a training's scalars go (finite numbers only), and when they are flushed."""

    def close(self) -> None:
        """Flush and release."""
        ...


class NoTracker:
    """Tracking off: nothing is recorded."""

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


class TensorBoardTracker:
    """TensorBoard event files under `folder` (tensorboardX's writer)."""

    def __init__(self, folder: Path) -> None:
        from tensorboardX import SummaryWriter  # type: ignore[import-untyped]

        self.folder = folder
        self._writer = SummaryWriter(logdir=str(folder))

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """One scalar per finite numeric value (JAX and NumPy scalars included)."""
        for key, value in values.items():
            number = _number(value)
            if number is not None:
                self._writer.add_scalar(key, number, global_step=int(step))

    def close(self) -> None:
        """Flush the event file."""
        self._writer.close()


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def make_tracker(name: str, output_dir: Path) -> Tracker:
    """The tracker `logger.name` asks for, writing under the job's output dir.

    Raises:
        ValueError: for an unknown name, listing the known ones.
    """
    if name == "none":
        return NoTracker()
    if name == "tensorboard":
        return TensorBoardTracker(output_dir / "tensorboard")
    raise ValueError(f"`logger.name` is {name!r}; allowed: {', '.join(TRACKERS)}")


class _TrackerOutput(KVWriter):
    """SB3's logger output that forwards every dump to a tracker."""

    def __init__(self, tracker: ScalarSink) -> None:
        self._tracker = tracker

    def write(
        self,
        key_values: dict[str, Any],
        key_excluded: dict[str, tuple[str, ...]],
        step: int = 0,
    ) -> None:
        """Forward the dumped values (SB3's step is its env-step counter)."""
        del key_excluded
        self._tracker.scalars(step, key_values)


def sb3_logger(tracker: ScalarSink) -> Logger:
    """An SB3 logger that records through `tracker` (losses, episode returns, timings)."""
    return Logger(folder=None, output_formats=[_TrackerOutput(tracker)])


def evaluation_scalars(point: EvalPoint) -> dict[str, float]:
    """The scalars of one periodic evaluation, named alike for every trainer."""
    episodes = point.episodes
    return {
        "eval/objective": float(point.value),
        "eval/o_goal_mean": float(episodes.o_goal.mean()),
        "eval/o_goal_std": float(episodes.o_goal.std()),
        "eval/default_return_mean": float(episodes.default_return.mean()),
    }
