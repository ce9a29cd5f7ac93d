"""The trainer protocol every backend adapter (SBX, Brax) implements."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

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


class Trainer(Protocol):
    """Trains one policy as the run spec says, evaluating it periodically on o_goal."""

    def train(self, spec: RunSpec, objective: Objective) -> TrainResult:
        """Train, evaluate every `spec.evaluation.every_steps`, select and re-evaluate."""
        ...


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
