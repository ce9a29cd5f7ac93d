"""The trainer protocol of every backend adapter (SBX, Brax) and their one evaluation protocol.

`Checkpoints` is that protocol: a backend learns, hands over its parameters at each
evaluation step and rolls a policy out on given reset seeds; everything else is here.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.objectives import Objective
from hpo_rs.spec import RunSpec

log = logging.getLogger(__name__)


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
    # part of `wall_s` spent compiling the training (None: the trainer cannot tell it apart)
    compile_wall_s: float | None = None
    selected_params: Any = None  # the selected checkpoint's policy parameters
    # writes the selected policy to a path and returns its format (None: the trainer cannot)
    save_policy: Callable[[Path], str] | None = None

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


class SavedPolicy(Protocol):
    """A training's selected policy read back from its file (`hpo_rs.policies`)."""

    format: str  # the record's `policy.format` this reader reads
    render_suffix: str  # what `render` writes: ".gif" (frames) or ".html" (a viewer)

    def act(self, obs: Any) -> Any:
        """Deterministic actions of a batch of observations (P, ...)."""
        ...

    def evaluate(self, seeds: tuple[int, ...]) -> EpisodeBatch:
        """Episodes on these reset seeds, as the training evaluated (the same o_goal)."""
        ...

    def render(
        self, seeds: tuple[int, ...], episodes: int, out: Path, fps: int, downsample: int
    ) -> EpisodeBatch:
        """Write the first `episodes` episodes of the evaluation on `seeds` to `out`."""
        ...


def whole_units(budget: int, unit: int) -> int:
    """How many indivisible training units fit `budget` env steps (at least one).

    Every trainer trains whole units (an SBX PPO rollout, a SAC collection step of every env,
    a Brax PPO update) and the libraries round the last one up, past the budget. Training
    the units that fit instead gives every configuration of a rung the same budget, less
    by under one unit and never more (what the sweeper counts).
    """
    return max(1, budget // unit)


def evaluation_count(spec: RunSpec) -> int:
    """Periodic evaluations of a training: one per `every_steps`, at least one (the end).

    The JAX trainers train in equal epochs of whole units between evaluations, so there are
    never more evaluations than units: otherwise each epoch would round up to one unit and
    the training overshoot its budget.
    """
    per_unit = spec.algo.hyperparameters.rollout_steps
    return max(
        1, min(spec.budget_steps // spec.evaluation.every_steps, spec.budget_steps // per_unit)
    )


def evaluation_epochs(units: int, wanted: int) -> int:
    """Equal evaluation epochs of whole units: the most, up to `wanted`, that divide `units`.

    The JAX trainers (Brax, rejax) train in equal epochs between evaluations, so `units` is
    split exactly (never rounded up past the budget) and never into more epochs than units.
    """
    return max(d for d in range(1, min(wanted, units) + 1) if units % d == 0)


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


def evaluation_scalars(point: EvalPoint) -> dict[str, float]:
    """The scalars of one periodic evaluation, named alike for every trainer."""
    episodes = point.episodes
    return {
        "eval/objective": float(point.value),
        "eval/o_goal_mean": float(episodes.o_goal.mean()),
        "eval/o_goal_std": float(episodes.o_goal.std()),
        "eval/default_return_mean": float(episodes.default_return.mean()),
    }


Rollout = Callable[[Any, tuple[int, ...]], EpisodeBatch]
"""(policy parameters, reset seeds) -> the deterministic policy's episodes, one per seed."""


class Checkpoints:
    """Periodic evaluations on fixed seeds, checkpoint selection and re-evaluation, once.

    A backend calls `record(env_steps, params)` at each evaluation step (the same reset seeds
    every time, so checkpoints compare on the same episodes), then `result(env_steps)` after
    learning: the checkpoint selected by `spec.evaluation.select`, re-evaluated on the fresh
    final seeds. The record reports o_goal from that re-evaluation; `spec.evaluation.fitness`
    says which of the two the sweeper is told (`hpo_rs.records`).
    """

    def __init__(
        self,
        spec: RunSpec,
        objective: Objective,
        tracker: ScalarSink,
        rollout: Rollout,
        started: float | None = None,
    ) -> None:
        self._spec = spec
        self._objective = objective
        self._tracker = tracker
        self._rollout = rollout
        self._start = time.perf_counter() if started is None else started  # the wall clock
        self.points: list[EvalPoint] = []
        self.params: list[Any] = []  # the policy parameters of each point
        self.eval_wall_s = 0.0

    def _evaluate(self, params: Any, env_steps: int, seeds: tuple[int, ...]) -> EvalPoint:
        start = time.perf_counter()
        episodes = self._rollout(params, seeds)
        self.eval_wall_s += time.perf_counter() - start
        return EvalPoint(env_steps, episodes, self._objective(episodes.o_goal))

    def record(self, env_steps: int, params: Any) -> EvalPoint:
        """A periodic evaluation of `params` after `env_steps` steps, tracked and logged."""
        point = self._evaluate(params, env_steps, self._spec.evaluation.eval_seeds)
        self.points.append(point)
        self.params.append(params)
        self._tracker.scalars(env_steps, evaluation_scalars(point))
        log.info(
            "eval @ %d steps: objective %.4g (o_goal mean %.4g)",
            env_steps,
            point.value,
            float(point.episodes.o_goal.mean()),
        )
        return point

    def result(self, env_steps: int) -> TrainResult:
        """Select a checkpoint and re-evaluate it on the final seeds.

        Raises:
            ValueError: when nothing was recorded.
        """
        points = tuple(self.points)
        index = select_checkpoint(points, self._objective, self._spec.evaluation.select)
        final = self._evaluate(
            self.params[index], points[index].env_steps, self._spec.evaluation.final_seeds
        )
        return TrainResult(
            evaluations=points,
            selected_index=index,
            final=final,
            env_steps=env_steps,
            wall_s=time.perf_counter() - self._start,
            eval_wall_s=self.eval_wall_s,
            selected_params=self.params[index],
        )
