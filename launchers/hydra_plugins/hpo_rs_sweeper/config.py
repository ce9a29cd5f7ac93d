"""Typed configuration of the hpo-rs sweepers, registered in Hydra's ConfigStore.

`hydra/sweeper=dehb` (DEHB) and `hydra/sweeper=random` (random search with the same budget
accounting, limits, failure policy, seeds and outputs). Light on purpose: Hydra imports this
module during plugin discovery (through a loader that leaves it out of `sys.modules`, which
is why it avoids `from __future__ import annotations`: dataclasses would fail to resolve).
"""

import math
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


@dataclass
class FidelityConf:
    """The fidelity: an integer override (training steps) with three rungs max/9, max/3, max."""

    key: str = "budget_steps"  # override key the integer budget is written to
    max: int = MISSING  # the full budget (the baseline's training steps)
    min: int | None = None  # default: max / eta**2 (three rungs)
    eta: int = 3
    quantum: int = 1  # budgets are multiples of this (PPO: the rollout size n_steps * n_envs)


@dataclass
class SeedsConf:
    """Each configuration is evaluated on every seed; fitness is the mean over seeds."""

    key: str = "seed"
    values: list[int] = field(default_factory=lambda: [5, 6, 7])
    mode: str = "per_seed"  # per_seed: one job per (configuration, seed); all: one job, list value


@dataclass
class LimitsConf:
    """Totals that are never overshot: pending work is reserved before submission."""

    brackets: int | None = None  # DEHB brackets (random search: trials of the same cost)
    n_trials: int | None = None  # configuration evaluations (one per (configuration, rung))
    env_steps: int | None = None  # budget units, seeds counted
    wall_time_s: float | None = None  # started jobs must be expected to finish by then
    on_exhaustion: str = "drain"  # drain: wait for in-flight jobs; cancel: cancel them


@dataclass
class FailureConf:
    """What a failed job (exception, NaN/inf, killed, timed out) becomes."""

    max_retries: int = 1
    failed_value: str = "worst"  # "worst" seen so far, or a number (in the task's raw units)
    max_failure_rate: float = 0.25  # abort the sweep when failed trials exceed this share ...
    min_trials: int = 4  # ... of at least this many finished trials


@dataclass
class DEConf:
    """Differential evolution inside the Hyperband brackets (DEHB)."""

    mutation_factor: float = 0.2
    crossover_prob: float = 0.5
    strategy: str = "rand1_bin"


@dataclass
class SweeperConf:
    """Shared by both sweepers."""

    _target_: str = MISSING
    params: dict[str, Any] = field(default_factory=dict)  # search space (sweep grammar or dicts)
    direction: str = "minimize"  # of the task's returned value; the sweeper is the only negater
    seed: int = 0
    fidelity: FidelityConf = field(default_factory=FidelityConf)
    seeds: SeedsConf = field(default_factory=SeedsConf)
    limits: LimitsConf = field(default_factory=LimitsConf)
    failure: FailureConf = field(default_factory=FailureConf)
    n_workers: int | None = None  # trials in flight; default: all of the machine's cores
    mode: str = "auto"  # auto: async with a submitit launcher, else batch; async; batch
    max_batch_size: int | None = None  # batch mode: jobs per launcher call
    poll_interval_s: float = 0.2
    resume: bool = False
    dry_run: bool = False  # write and print the fidelity schedule, launch nothing
    # the incumbent: the best trial at the full budget, or at any fidelity (the study's rule)
    incumbent: str = "full_budget"
    random_weights: dict[str, Any] = field(
        default_factory=dict
    )  # drawn per configuration (DEHB/RS)
    failed_fitness: float = math.inf  # internal fitness told for failures when no value was seen


@dataclass
class DEHBSweeperConf(SweeperConf):
    """DEHB: DE on Hyperband brackets (eta 3, rungs max/9, max/3, max)."""

    _target_: str = "hydra_plugins.hpo_rs_sweeper.sweeper.DEHBSweeper"
    de: DEConf = field(default_factory=DEConf)


@dataclass
class RandomSweeperConf(SweeperConf):
    """Random search at the full budget with DEHB's accounting."""

    _target_: str = "hydra_plugins.hpo_rs_sweeper.sweeper.RandomSweeper"


ConfigStore.instance().store(
    group="hydra/sweeper", name="dehb", node=DEHBSweeperConf, provider="hpo_rs"
)
ConfigStore.instance().store(
    group="hydra/sweeper", name="random", node=RandomSweeperConf, provider="hpo_rs"
)
