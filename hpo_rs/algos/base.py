"""The trainer protocol every backend adapter (SBX, Brax) implements."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.objectives import Objective
from hpo_rs.spec import RunSpec


@dataclass(frozen=True)
class EvalPoint:
    """One evaluation of the policy after `env_steps` training steps."""

    env_steps: int
    episodes: EpisodeBatch
    value: float  # the objective on these episodes


@dataclass(frozen=True)
class TrainResult:
    """A finished training: its periodic evaluations and the selected checkpoint."""

    evaluations: tuple[EvalPoint, ...]
    selected_index: int  # into `evaluations`: the best by the objective, or the last
    final: EvalPoint  # the selected checkpoint re-evaluated on fresh reset seeds
    env_steps: int  # env steps actually trained (may round up to the rollout size)
    wall_s: float
    eval_wall_s: float = 0.0  # part of `wall_s` spent evaluating (periodic and final)

    @property
    def selected(self) -> EvalPoint:
        """The evaluation point whose parameters were selected."""
        return self.evaluations[self.selected_index]


class ScalarSink(Protocol):
    """Where a trainer reports scalars while it trains (`hpo_rs.tracking.Tracker`)."""

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """Record `values` at env step `step`."""
        ...


class Trainer(Protocol):
    """Trains one policy as the run spec says, evaluating it periodically on o_goal."""

    def train(self, spec: RunSpec, objective: Objective, tracker: ScalarSink) -> TrainResult:
        """Train, evaluate every `spec.evaluation.every_steps`, select and re-evaluate.

        Every periodic evaluation and what the library reports while training go to
        `tracker` (a no-op unless tracking is on).
        """
        ...


def whole_units(budget: int, unit: int) -> int:
    """How many indivisible training units fit `budget` env steps (at least one).

    Every trainer trains whole units (an SBX PPO rollout, a SAC collection step of every env,
    a Brax PPO update) and the libraries round the last one up, past the budget. Training
    the units that fit instead gives every configuration of a rung the same budget, less
    by under one unit and never more (what the sweeper counts).
    """
    return max(1, budget // unit)


def select_checkpoint(points: tuple[EvalPoint, ...], objective: Objective, rule: str) -> int:
    """Index of the selected evaluation: the first best by `objective`, or the last.

    Raises:
        ValueError: on no points or an unknown rule.
    """
    if not points:
        raise ValueError("no evaluation points to select from")
    if rule == "last":
        return len(points) - 1
    if rule != "best":
        raise ValueError(f"unknown checkpoint selection {rule!r}; allowed: best, last")
    best = 0
    for i, point in enumerate(points[1:], start=1):
        if objective.is_better(point.value, points[best].value):
            best = i
    return best


def select_and_reevaluate(
    points: tuple[EvalPoint, ...],
    objective: Objective,
    spec: RunSpec,
    reevaluate: Callable[[int], EvalPoint],
) -> tuple[int, EvalPoint]:
    """The one evaluation protocol of every trainer, after its periodic evaluations.

    Select a checkpoint by `spec.evaluation.select`, then re-evaluate it on the fresh final
    reset seeds (`reevaluate(index)`, the trainer's own rollout). The record reports o_goal
    from the re-evaluation; `spec.evaluation.fitness` says which of the two the sweeper is told.
    """
    index = select_checkpoint(points, objective, spec.evaluation.select)
    return index, reevaluate(index)
