"""The run record: one JSON file per training job, written atomically.

What it carries of the code and the machine (versions, CPU, platform, git) comes from
`hpo_rs.provenance`.

Field names are the tidy results schema's (`analysis/schema.py`), so `analysis` reads records
directly.
"""

from __future__ import annotations

import dataclasses
import enum
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from hpo_rs.algos.base import EvalPoint, TrainResult
from hpo_rs.files import strict_json_value, write_atomic
from hpo_rs.objectives import Objective
from hpo_rs.provenance import cpu_model as cpu_model
from hpo_rs.provenance import git_revision, package_versions, platform_facts
from hpo_rs.provenance import host_key as host_key
from hpo_rs.spec import RunSpec

RECORD_NAME = "run_record.json"
SCHEMA_VERSION = 1

ADDED_FIELDS = frozenset({"compile_wall_s"})
"""Fields added since schema 1 that change no other field's meaning: None where a record
written before them lacks them."""


def to_jsonable(value: Any) -> Any:
    """Plain JSON types from dataclasses, enums, mappings, tuples and numpy values."""
    if isinstance(value, EvaluationSummary):  # its details flat beside its fields
        return to_jsonable(value.to_json())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return out
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclasses.dataclass(frozen=True)
class EvaluationSummary:
    """One evaluation of a policy as the record keeps it: its statistics and every episode.

    `details`: the env's own per-episode values (e.g. a task's completion), written into the
    JSON beside the declared fields as `<name>` (every episode) and `<name>_mean`.
    """

    env_steps: int
    objective_value: float
    o_goal_mean: float
    o_goal_std: float
    default_return_mean: float
    default_return_std: float
    n_episodes: int
    o_goal: list[float]
    default_return: list[float]
    length: list[int]
    direction: str
    details: dict[str, list[float]]

    @classmethod
    def of(cls, point: EvalPoint, objective: Objective) -> EvaluationSummary:
        """The summary of one evaluation point of a training."""
        episodes = point.episodes
        return cls(
            env_steps=point.env_steps,
            objective_value=point.value,
            o_goal_mean=float(episodes.o_goal.mean()),
            o_goal_std=float(episodes.o_goal.std()),
            default_return_mean=float(episodes.default_return.mean()),
            default_return_std=float(episodes.default_return.std()),
            n_episodes=episodes.n_episodes,
            o_goal=episodes.o_goal.tolist(),
            default_return=episodes.default_return.tolist(),
            length=episodes.length.tolist(),
            direction=objective.direction.value,
            details={name: v.tolist() for name, v in episodes.details.items()},
        )

    def to_json(self) -> dict[str, Any]:
        """The JSON object: the declared fields, each detail and its mean flat beside them."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        details = data.pop("details")
        direction = data.pop("direction")
        means = {f"{name}_mean": float(np.mean(v)) for name, v in details.items()}
        return {**data, **means, **details, "direction": direction}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> EvaluationSummary:
        """A summary read back; a key it does not declare is a detail (less the means).

        Raises:
            ValueError: naming the first declared field the data lacks.
        """
        return cls(**cls._fields_of(data))

    @classmethod
    def _fields_of(cls, data: Mapping[str, Any]) -> dict[str, Any]:
        if not isinstance(data, Mapping):
            raise ValueError(f"an evaluation summary is a JSON object, not {data!r}")
        names = [f.name for f in dataclasses.fields(cls) if f.name != "details"]
        missing = [name for name in names if name not in data]
        if missing:
            raise ValueError(f"an evaluation summary without `{missing[0]}`")
        extra = {k: v for k, v in data.items() if k not in names}
        details = {
            k: v
            for k, v in extra.items()
            if not (k.endswith("_mean") and k[: -len("_mean")] in extra)
        }
        return {**{name: data[name] for name in names}, "details": details}


@dataclasses.dataclass(frozen=True)
class SelectedCheckpoint(EvaluationSummary):
    """The evaluation point the selection rule chose: which one, by which rule and fitness."""

    index: int
    rule: str
    fitness: str

    def to_json(self) -> dict[str, Any]:
        """Its choice first, then its evaluation (`EvaluationSummary.to_json`)."""
        summary = super().to_json()
        choice = {key: summary.pop(key) for key in ("index", "rule", "fitness")}
        return {**choice, **summary}


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """A finished training's record (`run_record.json`): the one declaration of its fields.

    `analysis` reads these files (through the campaign's manifest); a change of a field's
    meaning or name bumps SCHEMA_VERSION.
    """

    schema_version: int
    status: str  # ok (a configuration refused before training writes an InfeasibleRecord)
    environment: str
    algorithm: str
    objective: str
    protocol: str  # as_printed | as_run
    seed: int
    evaluation_seeds: list[int]
    final_evaluation_seeds: list[int]
    budget: str  # the budget group's name
    budget_steps: int | None  # the fidelity a sweep asked for; None: the full budget
    max_budget_steps: int
    objective_value: float  # what the sweeper is told (`evaluation.fitness`: fresh or periodic)
    direction: str
    o_goal_mean: float  # the final, fresh evaluation
    o_goal_std: float
    default_return_mean: float
    default_return_std: float
    n_episodes: int
    env_steps: int
    wall_s: float
    train_wall_s: float
    eval_wall_s: float
    # the part of train_wall_s spent compiling (rejax: its program, or its load from the
    # persistent cache); None where a trainer compiles as it goes (SBX, Brax)
    compile_wall_s: float | None
    selected_checkpoint: SelectedCheckpoint
    final_evaluation: EvaluationSummary  # the fresh re-evaluation of the selected checkpoint
    evaluations: list[EvaluationSummary]  # the periodic ones, in training order
    overrides: list[str]
    config: dict[str, Any]  # the resolved config
    spec: dict[str, Any]
    gamma: float
    reward: dict[str, Any]
    policy: dict[str, Any] | None  # the selected policy's file beside the record
    versions: dict[str, str | None]
    platform: dict[str, Any]
    git_revision: str | None

    def to_json(self) -> dict[str, Any]:
        """The JSON object of `run_record.json`."""
        return cast(dict[str, Any], to_jsonable(self))

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RunRecord:
        """A finished record read back (`run_record.json`); keys it does not declare ignored.

        Raises:
            ValueError: naming the first field the data lacks, or a status other than ok.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [name for name in names if name not in data and name not in ADDED_FIELDS]
        if missing:
            raise ValueError(f"not a finished run record: no `{missing[0]}`")
        if data["status"] != "ok":
            raise ValueError(f"not a finished run record: status {data['status']!r}")
        fields: dict[str, Any] = {name: data.get(name) for name in names}
        try:
            fields["selected_checkpoint"] = SelectedCheckpoint.from_json(
                data["selected_checkpoint"]
            )
            fields["final_evaluation"] = EvaluationSummary.from_json(data["final_evaluation"])
            fields["evaluations"] = [EvaluationSummary.from_json(p) for p in data["evaluations"]]
        except (TypeError, ValueError) as err:
            raise ValueError(f"not a finished run record: {err}") from err
        return cls(**fields)


def build_record(
    config: Mapping[str, Any],
    spec: RunSpec,
    objective: Objective,
    result: TrainResult,
    overrides: list[str],
    wall_s: float,
    reward_facts: Mapping[str, Any],
    policy: Mapping[str, Any] | None = None,
) -> RunRecord:
    """The run record of a finished training (o_goal and returns from the fresh re-evaluation).

    `reward_facts` are the env's derived reward values (normalisation factors, normalised
    weights), recorded beside the weights as configured; `policy` the saved policy file
    (`hpo_rs.policies.save_policy`), None where none was written.
    """
    final = EvaluationSummary.of(result.final, objective)
    selected = SelectedCheckpoint(
        **dataclasses.asdict(EvaluationSummary.of(result.selected, objective)),
        index=result.selected_index,
        rule=spec.evaluation.select,
        fitness=spec.evaluation.fitness,
    )
    # what the sweeper is told (`evaluation.fitness`); o_goal and returns stay the re-evaluation's
    told = final if spec.evaluation.fitness == "reevaluated" else selected
    return RunRecord(
        schema_version=SCHEMA_VERSION,
        status="ok",
        environment=spec.env.name,
        algorithm=spec.algo.name,
        objective=spec.objective.name,
        protocol=spec.protocol,
        seed=spec.seed,
        evaluation_seeds=list(spec.evaluation.eval_seeds),
        final_evaluation_seeds=list(spec.evaluation.final_seeds),
        budget=spec.budget_name,
        budget_steps=spec.budget_steps,
        max_budget_steps=spec.max_budget_steps,
        objective_value=told.objective_value,
        direction=objective.direction.value,
        o_goal_mean=final.o_goal_mean,
        o_goal_std=final.o_goal_std,
        default_return_mean=final.default_return_mean,
        default_return_std=final.default_return_std,
        n_episodes=final.n_episodes,
        env_steps=result.env_steps,
        wall_s=wall_s,
        train_wall_s=result.wall_s,
        eval_wall_s=result.eval_wall_s,
        compile_wall_s=result.compile_wall_s,
        selected_checkpoint=selected,
        final_evaluation=final,
        evaluations=[EvaluationSummary.of(p, objective) for p in result.evaluations],
        overrides=overrides,
        config=to_jsonable(config),
        spec=to_jsonable(spec),
        gamma=spec.algo.gamma,
        reward={
            "weights": dict(spec.env.reward.weights),
            "scale": spec.env.reward.scale,
            "normalization": spec.env.reward.normalization,
            **reward_facts,
        },
        policy=dict(policy) if policy is not None else None,
        versions=package_versions(),
        platform=platform_facts(),
        git_revision=git_revision(),
    )


@dataclasses.dataclass(frozen=True)
class InfeasibleRecord:
    """The record of a configuration refused before training (a defined, recorded failure).

    Written where a finished run's `RunRecord` would be, so a sweep's job folder always says
    what happened; `RunRecord.from_json` refuses it (status `infeasible`).
    """

    schema_version: int
    status: str  # infeasible
    reason: str
    overrides: list[str]
    config: dict[str, Any]  # the resolved config
    versions: dict[str, str | None]
    platform: dict[str, Any]
    git_revision: str | None

    def to_json(self) -> dict[str, Any]:
        """The JSON object of `run_record.json`."""
        return cast(dict[str, Any], to_jsonable(self))


def build_infeasible_record(
    config: Mapping[str, Any], reason: str, overrides: list[str]
) -> InfeasibleRecord:
    """The record of a configuration the environment cannot run, with the reason it gave."""
    return InfeasibleRecord(
        schema_version=SCHEMA_VERSION,
        status="infeasible",
        reason=reason,
        overrides=overrides,
        config=to_jsonable(config),
        versions=package_versions(),
        platform=platform_facts(),
        git_revision=git_revision(),
    )


def write_record(path: Path, record: Mapping[str, Any]) -> None:
    """Write `record` as strict JSON atomically: a reader sees the old file or the whole new one.

    A NaN or infinite number (a diverged training's return) is written as null, and the
    record's `non_finite` lists where: no JSON reader has to accept `NaN`.
    """
    found: list[str] = []
    strict = strict_json_value(dict(record), found=found)
    if found:
        strict["non_finite"] = found
    write_atomic(path, json.dumps(strict, indent=2, allow_nan=False))
