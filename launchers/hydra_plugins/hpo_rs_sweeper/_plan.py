"""A sweep's plan, computed purely from its config and command line before anything runs.

`plan(...)` validates every input (naming the key) and returns a `SweepPlan`: the fixed
overrides, the search space, the fidelity schedule, the limits and the header a resume must
match. The dry run prints it; the run executes it. Also here: how a trial becomes overrides.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra_plugins.hpo_rs_sweeper._events import Seed
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule, make_schedule
from hydra_plugins.hpo_rs_sweeper._optimizers import OPTIMIZERS, Optimizer, optimizer_entry
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from hydra_plugins.hpo_rs_sweeper._trials import Trial, derive_seed
from hydra_plugins.hpo_rs_sweeper._warm_start import load_configurations, to_vector
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf
from omegaconf import DictConfig, OmegaConf

_PARSER = OverridesParser.create()  # Hydra's override grammar


def split_arguments(arguments: list[str]) -> tuple[list[str], dict[str, str]]:
    """Command-line overrides: fixed ones (passed to every job) and sweeps (added to the space)."""
    fixed, sweeps = [], {}
    for override in _PARSER.parse_overrides(arguments):
        if override.is_sweep_override():
            # the value as typed (Hydra cannot print a sweep back); the space parses it again
            line = override.input_line or ""  # pragma: no mutate (the parser always sets it)
            sweeps[override.key_or_group] = line.partition("=")[2]
        else:
            fixed.append(override.input_line or "")  # pragma: no mutate (as above)
    return fixed, sweeps


def check_paths(config: DictConfig, names: list[str]) -> None:
    """Every searched parameter must exist in the composed config (`+key` adds a new one)."""
    missing = object()
    for name in names:
        if name.startswith("+"):
            continue
        if OmegaConf.select(config, name, default=missing) is missing:
            raise SearchSpaceError(
                f"`{name}`: no such key in the composed config; check the parameter path"
            )


def format_value(value: Any) -> str:
    """A parameter value in Hydra's override grammar."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    text = str(value)
    # bare where Hydra reads the text back as this string (`12` or `true` it reads as others)
    if re.fullmatch(r"[\w.]+", text) and _PARSER.parse_override(f"k={text}").value() == text:
        return text
    return "'" + text.replace("'", "\\'") + "'"


def draw_random_weights(
    spec: dict[str, Any], config: dict[str, Any], sweep_seed: int
) -> dict[str, float]:
    """Reward weights drawn uniformly in their ranges, seeded by the configuration (DEHB/RS).

    `spec` maps a parameter path to `[low, high]`; the same hyperparameters always get the
    same weights, whatever the seed or budget.
    """
    rng = np.random.default_rng(derive_seed(config, sweep_seed))
    out = {}
    for name in sorted(spec):
        low, high = (float(x) for x in spec[name])
        if low > high:
            raise ValueError(f"`hydra.sweeper.random_weights.{name}`: low {low} > high {high}")
        out[name] = float(rng.uniform(low, high))
    return out


def trial_overrides(trial: Trial, conf: SweeperConf) -> list[str]:
    """A trial's own overrides: its parameters, its random weights, its budget."""
    overrides = [f"{k}={format_value(v)}" for k, v in sorted(trial.config.items())]
    if conf.random_weights:
        weights = draw_random_weights(conf.random_weights, trial.config, conf.seed)
        overrides += [f"{k}={format_value(v)}" for k, v in weights.items()]
    return [*overrides, f"{conf.fidelity.key}={trial.budget}"]


def trial_seeds(conf: SweeperConf) -> list[Seed]:
    """A trial's runs: one per seed, or one with all seeds (seeds.mode=all)."""
    seeds = tuple(conf.seeds.values)
    return [seeds] if conf.seeds.mode == "all" else list(seeds)


def seed_override(conf: SweeperConf, seed: Seed) -> str:
    """The override that gives one run its seed(s)."""
    text = "[" + ",".join(map(str, seed)) + "]" if isinstance(seed, tuple) else str(seed)
    return f"{conf.seeds.key}={text}"


def schedule_record(schedule: Schedule, algorithm: str, conf: SweeperConf) -> dict[str, Any]:
    """What `fidelity_schedule.yaml` records (the optimiser adds its total cost).

    The sweeper's inputs it resolved (seeds, fidelity key, direction) are written as values:
    `multirun.yaml` keeps the config's interpolations (`${hpo_rs.sweep_seeds:}`), which only
    a process with the resolvers registered can read, so readers of a sweep (the demo, the
    campaign) take these from here.
    """
    return {
        "algorithm": algorithm,
        "eta": schedule.eta,
        "rungs": [
            f"max/{schedule.eta ** (schedule.s_max - r)}" if r < schedule.s_max else "max"
            for r in range(schedule.s_max + 1)
        ],
        "budgets": list(schedule.budgets),
        "bracket_sizes": {
            f"s={s}": list(schedule.bracket_sizes(s)) for s in range(schedule.s_max, -1, -1)
        },
        "n_seeds": len(conf.seeds.values),
        "seeds": list(conf.seeds.values),
        "seed_key": conf.seeds.key,
        "fidelity_key": conf.fidelity.key,
        "direction": conf.direction,
    }


def pack_record(schedule: Schedule, conf: SweeperConf, space: Any) -> dict[str, Any]:
    """The packs a sweep will run (the dry run shows them): jobs per rung, programs per budget.

    A rung of n trials is at least ceil(n / size) jobs; trials whose `static` parameters differ
    never share one, so a budget has at most as many programs as those parameters have
    combinations of values.

    Raises:
        SearchSpaceError: for a static key that is not a parameter of the space.
    """
    unknown = sorted(set(conf.pack.static) - set(space))
    if unknown:
        raise SearchSpaceError(
            f"`hydra.sweeper.pack.static` names {unknown}, not parameters of the search space; "
            f"its parameters: {', '.join(sorted(space))}"
        )
    sizes = [space[name].size for name in conf.pack.static]
    size = conf.pack.size
    return {
        "size": size,
        "static": list(conf.pack.static),
        "min_jobs_per_rung": {
            f"s={s}": [-(-n // size) for n in schedule.bracket_sizes(s)]
            for s in range(schedule.s_max, -1, -1)
        },
        "max_programs_per_budget": int(np.prod(sizes)) if all(np.isfinite(sizes)) else None,
    }


@dataclass(frozen=True)
class SweepPlan:
    """Everything a sweep will do, decided before it starts."""

    algorithm: str
    conf: SweeperConf
    fixed: tuple[str, ...]  # command-line overrides every job gets
    params: dict[str, Any]  # the search space, command-line sweeps included
    schedule: Schedule
    n_trials: int | None  # the optimiser's trial limit (random search: from the brackets)
    record: dict[str, Any]  # fidelity_schedule.yaml
    warm_start: tuple[dict[str, Any], ...] = ()  # asked first, in order (`_warm_start.py`)

    @property
    def total_env_steps(self) -> int | None:
        """The whole sweep's cost when its limits fix it (for the ETA)."""
        planned: int | None = self.record.get("total_env_steps")
        limit = self.conf.limits.env_steps
        return min(t for t in (planned, limit) if t) if (planned or limit) else None

    @property
    def text(self) -> str:
        """The schedule as YAML (the dry run's output)."""
        return OmegaConf.to_yaml(OmegaConf.create(self.record))

    @property
    def header(self) -> dict[str, Any]:
        """What decides the trials: a resume must match it exactly (limits may change)."""
        conf = self.conf
        return {
            "algorithm": self.algorithm,
            "fixed_overrides": list(self.fixed),
            "space": self.params,
            "random_weights": conf.random_weights,
            "seeds": list(conf.seeds.values),
            "seed_key": conf.seeds.key,
            "seed_mode": conf.seeds.mode,
            "direction": conf.direction,
            "fidelity_key": conf.fidelity.key,
            "budgets": list(self.schedule.budgets),
            "sweep_seed": conf.seed,
            **optimizer_entry(self.algorithm).header(conf),
            # the configurations, not the paths: an edited source cannot change a resume
            **(
                {
                    "warm_start_sources": list(conf.warm_start),
                    "warm_start": [dict(c) for c in self.warm_start],
                }
                if conf.warm_start
                else {}
            ),
        }

    def new_optimizer(self) -> Optimizer:
        """A fresh optimizer of this plan (same seed: the same trials in the same order)."""
        # The optimisers draw from their own generators; the space's seed is never used.
        space = to_configspace(self.params, seed=self.conf.seed)  # pragma: no mutate
        entry = optimizer_entry(self.algorithm)
        optimizer = entry.make(space, self.schedule, self.conf, self.n_trials)
        if self.warm_start:
            assert entry.warm_start is not None, "refused by plan()"  # pragma: no mutate
            entry.warm_start(optimizer, [to_vector(c, space) for c in self.warm_start])
        return optimizer


def plan(
    algorithm: str,
    conf: SweeperConf,
    arguments: list[str],
    task_config: DictConfig | None = None,
    params_without: Callable[[str], dict[str, Any]] | None = None,
    journaled_warm_start: list[dict[str, Any]] | None = None,
) -> SweepPlan:
    """Validate the sweep's inputs and plan it; nothing is written or launched.

    `journaled_warm_start`: a resumed sweep's warm-start configurations, from its journal
    (its sources are not read again: they may have changed or gone since).

    Raises:
        SearchSpaceError, FidelityError, ValueError: naming the offending key.
    """
    fixed, cli_sweeps = split_arguments(arguments)
    params = {**conf.params, **cli_sweeps}
    for override in fixed:
        key = override.partition("=")[0].lstrip("+~")
        # a fixed value the space derives from (the baseline of a relative choice) matters;
        # one the space ignores would be overridden in every job without a word
        if key in params and (params_without is None or params_without(override) == params):
            raise SearchSpaceError(
                f"`{key}` is in the search space, so its fixed value {override!r} would be "
                f"ignored: drop the override, or take `{key}` out of hydra.sweeper.params"
            )
    # the space's own errors, before all else (its seed: as in `new_optimizer`)
    space = to_configspace(params, seed=conf.seed)  # pragma: no mutate
    if all(hp.size == 1 for hp in space.values()) and not conf.random_weights:
        raise SearchSpaceError(
            f"every parameter of the search space has one value ({sorted(params)}): the sweep "
            "would train one configuration over and over; give a parameter a range, or run "
            "that configuration once without -m"
        )
    if task_config is not None:
        check_paths(task_config, [*params, *conf.random_weights])
    overlap = sorted(set(params) & set(conf.random_weights))
    if overlap:
        raise SearchSpaceError(
            f"{overlap}: a parameter cannot be both searched and drawn at random"
        )
    fidelity = conf.fidelity
    schedule = make_schedule(fidelity.max, fidelity.min, fidelity.eta, fidelity.quantum)
    n_seeds = len(conf.seeds.values)
    one_trial = schedule.budgets[0] * n_seeds
    if conf.limits.env_steps is not None and conf.limits.env_steps < one_trial:
        raise ValueError(
            f"`hydra.sweeper.limits.env_steps` ({conf.limits.env_steps}) is less than one trial "
            f"at the lowest budget ({schedule.budgets[0]} x {n_seeds} seeds = {one_trial}): "
            "the sweep would run nothing"
        )
    entry = optimizer_entry(algorithm)
    n_trials = entry.trial_limit(schedule, conf)
    record = schedule_record(schedule, algorithm, conf) | entry.cost(
        schedule, conf, n_trials, n_seeds
    )
    if conf.pack.size > 1:
        record["pack"] = pack_record(schedule, conf, space)
    if conf.warm_start and entry.warm_start is None:
        raise SearchSpaceError(
            f"`hydra.sweeper.warm_start`: the {algorithm} optimiser takes no warm start (its "
            "registry entry declares none); those that do: "
            + ", ".join(sorted(n for n, e in OPTIMIZERS.items() if e.warm_start is not None))
        )
    if journaled_warm_start is not None:
        warm = tuple(journaled_warm_start)
    else:
        drawn = frozenset(conf.random_weights)
        warm = tuple(load_configurations(list(conf.warm_start), space, drawn))
    return SweepPlan(algorithm, conf, tuple(fixed), params, schedule, n_trials, record, warm)
