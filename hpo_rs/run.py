"""The Hydra task: one configuration in, one trained and evaluated policy and its record out."""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from hpo_rs import resolvers
from hpo_rs.algos.base import ScalarSink
from hpo_rs.algos.registry import make_trainer, trainer_entry
from hpo_rs.envs import complete_env, env_adapter
from hpo_rs.execution import (
    EXECUTION_KEYS,
    before_jax_starts,
    build_execution_spec,
    use_compilation_cache,
)
from hpo_rs.objectives import Objective
from hpo_rs.policies import save_policy
from hpo_rs.records import (
    RECORD_NAME,
    RunRecord,
    build_infeasible_record,
    build_record,
    to_jsonable,
    write_record,
)
from hpo_rs.spec import TASK_KEYS, RunSpec, build_run_spec
from hpo_rs.tracking import make_tracker
from hpo_rs.typed import InfeasibleConfig, require

log = logging.getLogger(__name__)
resolvers.register()  # before Hydra composes: the sweeper's inputs are derived from the config


def make_objective(spec: RunSpec) -> Objective:
    """The objective of `spec`: the env's task objective direction with the chosen weights."""
    return Objective(
        direction=spec.env.task_objective.direction,
        mean_weight=spec.objective.mean_weight,
        std_weight=spec.objective.std_weight,
    )


def check_top_level_keys(config: Mapping[str, Any]) -> None:
    """Refuse a top-level key that no layer owns: the task's, execution's or the others'.

    Raises:
        ConfigError: naming the unknown keys and every allowed one.
    """
    known = TASK_KEYS | EXECUTION_KEYS | resolvers.LAYER_KEYS
    unknown = sorted(set(config) - known)
    require(not unknown, f"unknown top-level key(s) {unknown}; allowed: {', '.join(sorted(known))}")


def prepare(config: dict[str, Any]) -> RunSpec:
    """The validated run spec, the env's and the trainer's own checks included; nothing is built.

    The execution settings are checked too (`build_execution_spec`), so one call refuses any
    bad value of the config, and applied where they must be before JAX starts (an env's probe
    here may start it: `before_jax_starts`).

    Raises:
        ConfigError: for invalid configuration, naming the key and the allowed values.
        InfeasibleConfig: for valid values the environment cannot run together.
    """
    before_jax_starts(build_execution_spec(config))
    check_top_level_keys(config)
    # a generic env's terms are discovered by its adapter before the spec can be validated
    spec = build_run_spec({**config, "env": complete_env(config["env"])})
    env_adapter(spec.env).validate(spec.env)
    trainer_entry(spec.env.trainer).check(spec.algo.hyperparameters)
    return spec


def run(config: dict[str, Any], output_dir: Path, overrides: list[str]) -> RunRecord:
    """Validate, train, evaluate and write the run record; returns the record.

    Raises:
        ConfigError: before anything is trained or written, for invalid configuration.
        InfeasibleConfig: before anything is trained, after writing an `infeasible` record.
    """
    return run_seeds([config], [output_dir], [overrides])[0]


def run_seeds(
    configs: list[dict[str, Any]], output_dirs: list[Path], overrides: list[list[str]]
) -> list[RunRecord]:
    """`run` for several configs of one env, algorithm and objective, each into its folder.

    They may differ in their seeds (one job's seeds) and in their hyperparameters and reward
    weights (a packed job's trials); `overrides`: each one's command line, for its record. A
    trainer that trains several together (`train_seeds`: rejax's vmapped programs) gets them
    all at once; any other trains them one after the other. Either way each gets its own
    record, policy and tracking run, alike.

    Raises:
        ConfigError, InfeasibleConfig: as `run`, before anything is trained.
    """
    start = time.perf_counter()
    execution = build_execution_spec(configs[0])
    records: dict[int, RunRecord] = {}
    if execution.reuse_records:
        for i, (config, output_dir) in enumerate(zip(configs, output_dirs, strict=True)):
            done = _finished_record(output_dir / RECORD_NAME, config)
            if done is not None:
                log.info(
                    "reusing the finished record of this exact configuration in %s", output_dir
                )
                records[i] = done
    todo = [i for i in range(len(configs)) if i not in records]
    if not todo:
        return [records[i] for i in range(len(configs))]
    before_jax_starts(execution)  # a generic Brax env's probe (in `prepare`) compiles already
    use_compilation_cache(execution.compilation_cache_dir)
    specs = [_spec_or_infeasible_record(configs[i], output_dirs[i], overrides[i]) for i in todo]
    objective = make_objective(specs[0])
    trainer = make_trainer(specs[0].env.trainer)
    together = getattr(trainer, "train_seeds", None)
    if together is not None and len(specs) > 1:
        recorded = [RecordedScalars() for _ in specs]
        results = together(specs, objective, recorded)
    else:
        recorded, results = [], []
    for n, (i, spec) in enumerate(zip(todo, specs, strict=True)):
        tracker = make_tracker(execution.logger, output_dirs[i], configs[i])
        try:
            if recorded:
                recorded[n].replay(tracker)
                result = results[n]
            else:
                result = trainer.train(spec, objective, tracker)
            facts = env_adapter(spec.env).reward_facts(spec.env)
            policy = save_policy(result, output_dirs[i]) if execution.save_policy else None
            wall_s = time.perf_counter() - start
            record = build_record(
                configs[i], spec, objective, result, overrides[i], wall_s, facts, policy
            )
            write_record(output_dirs[i] / RECORD_NAME, record.to_json())  # before tracking
            tracker.summary(record.env_steps, _final_scalars(record), _trial(spec))
        finally:
            tracker.close()
        records[i] = record
    return [records[i] for i in range(len(configs))]


class RecordedScalars:
    """A trainer's scalars kept while seeds train together, replayed into each seed's tracker.

    The tracking runs then open one after the other, as they do for a trainer that trains
    one seed at a time (W&B keeps one run open per process).
    """

    def __init__(self) -> None:
        self.calls: list[tuple[int, dict[str, Any]]] = []

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """Keep `values` at env step `step`."""
        self.calls.append((step, dict(values)))

    def replay(self, tracker: ScalarSink) -> None:
        """Every kept call, in order."""
        for step, values in self.calls:
            tracker.scalars(step, values)


def _final_scalars(record: RunRecord) -> dict[str, float]:
    """What a sweep reads of a finished training: the told value first."""
    return {
        "told_value": record.objective_value,  # what the sweeper is told
        "o_goal_mean": record.o_goal_mean,
        "o_goal_std": record.o_goal_std,
        "default_return_mean": record.default_return_mean,  # the default-shaped return
    }


def _trial(spec: RunSpec) -> dict[str, Any]:
    """The trial's hyperparameters and reward weights, flat (TensorBoard's HParams view)."""
    hyperparameters = dataclasses.asdict(spec.algo.hyperparameters)
    return {
        **{f"algo.{k}": v for k, v in hyperparameters.items()},
        **{f"reward.{k}": w for k, w in spec.env.reward.effective_weights.items()},
        "reward.scale": spec.env.reward.scale,
        "seed": spec.seed,
    }


def _finished_record(path: Path, config: dict[str, Any]) -> RunRecord | None:
    """The record at `path` if it finished (`ok`) with exactly this resolved config."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        record = RunRecord.from_json(data)
    except (json.JSONDecodeError, ValueError):
        return None  # torn (a foreign file: ours are atomic), unfinished or incomplete: retrain
    return record if record.config == to_jsonable(config) else None


def summary(record: RunRecord, path: Path) -> str:
    """A short human summary of a run record."""
    r = record
    return (
        f"{r.environment} {r.algorithm} ({r.objective} objective, {r.budget} budget, seed "
        f"{r.seed}): trained {r.env_steps} steps in {r.wall_s:.1f} s; selected checkpoint @ "
        f"{r.selected_checkpoint.env_steps} steps; o_goal {r.o_goal_mean:.2f} +- "
        f"{r.o_goal_std:.2f}, default-shaped return {r.default_return_mean:.2f} +- "
        f"{r.default_return_std:.2f} over {r.n_episodes} fresh episodes; objective "
        f"({r.direction}) = {r.objective_value:.4g}; record: {path}"
    )


def check_config(cfg: DictConfig) -> None:
    """The sweeper's task check (`hydra.sweeper.validate_task`): a trial's config must build.

    Called once by the driver with the first trial's composed config, before any job, so a
    mistake in the fixed settings is one clear error instead of a sweep of failed jobs. A
    sampled configuration the environment cannot run (InfeasibleConfig) is no such mistake:
    that trial is recorded as infeasible when it runs.

    Raises:
        ConfigError: naming the key and the allowed values.
    """
    config = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    seeds = config["seed"] if isinstance(config["seed"], list) else [config["seed"]]
    for seed in seeds:
        try:
            prepare({**config, "seed": seed})
        except InfeasibleConfig:
            pass  # valid settings the env cannot run together: that trial's outcome, no error


CONFIG_DIR = Path(__file__).resolve().parent.parent / "conf"


def _job_seeds(config: dict[str, Any], output_dir: Path) -> list[tuple[dict[str, Any], Path]]:
    """A job's trainings: its config, or one per seed of `seed=[a,b,...]` in `seed_<n>/`.

    A seed list is the sweeper's one-job-for-all-seeds mode.
    """
    seeds = config["seed"]
    if not isinstance(seeds, list):
        return [(config, output_dir)]
    return [({**config, "seed": seed}, output_dir / f"seed_{seed}") for seed in seeds]


def _job_return(records: list[RunRecord], seeds: Any) -> dict[str, Any]:
    """What a job returns the sweeper: its value (one per seed for a seed list), its steps."""
    values = [float(record.objective_value) for record in records]
    steps = sum(record.env_steps for record in records)
    return {"values": values if isinstance(seeds, list) else values[0], "env_steps": steps}


def run_pack(members: list[tuple[DictConfig, DictConfig]]) -> list[dict[str, Any] | Exception]:
    """The sweeper's pack function (`hydra.sweeper.pack.function`): several jobs in this one.

    Each member is a job as `main` gets it (its config; its Hydra config: folder and
    command line). Every training of every member goes to one `run_seeds`, so rejax trains
    each group of same-shaped trainings in one vmapped program. Returns per member `main`'s
    return, or the exception that failed that member alone: a config that fails its checks
    (an infeasible one with its record, as `main` writes it), or a training that raised.
    """
    failed: dict[int, Exception] = {}
    jobs: list[tuple[int, Any, list[tuple[dict[str, Any], Path]], list[str]]] = []
    for m, (cfg, hydra_cfg) in enumerate(members):
        config = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
        overrides = list(hydra_cfg.overrides.task)
        trainings = _job_seeds(config, Path(hydra_cfg.runtime.output_dir))
        try:
            for seed_config, folder in trainings:
                _spec_or_infeasible_record(seed_config, folder, overrides)
        except Exception as err:  # noqa: BLE001 - that member's failure, told to the sweeper
            failed[m] = err
            continue
        jobs.append((m, config["seed"], trainings, overrides))
    flat = [(training, overrides) for *_, trainings, overrides in jobs for training in trainings]
    try:
        records = iter(
            run_seeds([c for (c, _), _ in flat], [d for (_, d), _ in flat], [o for _, o in flat])
            if flat
            else []
        )
    except Exception as err:  # noqa: BLE001 - one program: its failure is every member's
        return [failed.get(m, err) for m in range(len(members))]
    returns: dict[int, dict[str, Any] | Exception] = dict(failed)
    for m, seeds, trainings, _ in jobs:
        mine = [next(records) for _ in trainings]
        for record, (_, folder) in zip(mine, trainings, strict=True):
            log.info(summary(record, folder / RECORD_NAME))
        returns[m] = _job_return(mine, seeds)
    return [returns[m] for m in range(len(members))]


def _spec_or_infeasible_record(
    config: dict[str, Any], output_dir: Path, overrides: list[str]
) -> RunSpec:
    """The task's spec (`prepare`); for a config the env cannot run, its record first.

    Raises:
        ConfigError: for invalid configuration.
        InfeasibleConfig: after writing the `infeasible` record into `output_dir`.
    """
    try:
        return prepare(config)
    except InfeasibleConfig as err:
        output_dir.mkdir(parents=True, exist_ok=True)
        infeasible = build_infeasible_record(config, str(err), overrides)
        write_record(output_dir / RECORD_NAME, infeasible.to_json())
        raise


@hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name="config")
def main(cfg: DictConfig) -> dict[str, Any]:
    """Hydra entry point; returns `{"values": <objective value>, "env_steps": <trained>}`.

    The value is the sweeper's raw value; the env steps trained (at most the budget, less by
    under one unit) are what the sweeper counts as the job's cost. With `seed=[a,b,...]` (the
    sweeper's one-job-for-all-seeds mode) the seeds train one after the other in this
    process, sharing its compiled programs (a trainer that can, rejax's, trains them in one
    vmapped program); each writes its record under `seed_<n>/`, and the job returns their
    values in seed order and their steps summed.
    """
    hydra_cfg: Any = HydraConfig.get()  # a DictConfig of HydraConf's schema
    (result,) = run_pack([(cfg, hydra_cfg)])  # a job is a pack of one
    if isinstance(result, Exception):
        raise result  # as the training raised it: the sweeper reads its `retryable`
    return result
