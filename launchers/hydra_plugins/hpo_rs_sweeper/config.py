"""Typed configuration of the hpo-rs sweepers, registered in Hydra's ConfigStore.

`hydra/sweeper=dehb` (DEHB) and `hydra/sweeper=random` (random search with the same budget
accounting, limits, failure policy, seeds and outputs). The sweep uses these dataclasses end
to end (`typed_conf`: `OmegaConf.to_object` of the schema), and each one checks its own
values on construction, naming the key, so nonsense never reaches a job. Choices are `str`
checked against a tuple because omegaconf 2.3 has no `Literal` fields.

Light on purpose: Hydra imports this module during plugin discovery (through a loader that
leaves it out of `sys.modules`, which is why it avoids `from __future__ import annotations`:
dataclasses would fail to resolve).
"""

import math
import os
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf


def _choice(key: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"`hydra.sweeper.{key}` is {value!r}; allowed: {', '.join(allowed)}")


MAX_POLL_INTERVAL_S = 60.0


def _at_least(key: str, value: float | None, low: float, strict: bool = False) -> None:
    if value is not None and (value <= low if strict else value < low):
        raise ValueError(
            f"`hydra.sweeper.{key}` is {value}; it must be {'>' if strict else '>='} {low}"
        )


@dataclass
class FidelityConf:
    """The fidelity: an integer override (training steps) with three rungs max/9, max/3, max.

    The range itself (min <= max, eta, quantum) is checked where the schedule is built.
    """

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

    def __post_init__(self) -> None:
        if not self.values:
            raise ValueError("`hydra.sweeper.seeds.values` is empty; give at least one seed")
        if len(set(self.values)) != len(self.values):
            raise ValueError(
                f"`hydra.sweeper.seeds.values` {list(self.values)} repeats a seed: every "
                "configuration would train twice on it"
            )
        _choice("seeds.mode", self.mode, ("per_seed", "all"))

    @property
    def n_values(self) -> int:
        """Values one job returns: one per seed with mode `all`, else one."""
        return len(self.values) if self.mode == "all" else 1


@dataclass
class LimitsConf:
    """Totals that are never overshot: pending work is reserved before submission."""

    brackets: int | None = None  # DEHB brackets (random search: trials of the same cost)
    n_trials: int | None = None  # configuration evaluations (one per (configuration, rung))
    env_steps: int | None = None  # budget units, seeds counted
    wall_time_s: float | None = None  # started jobs must be expected to finish by then
    on_exhaustion: str = "drain"  # drain: wait for in-flight jobs; cancel: cancel them

    def __post_init__(self) -> None:
        _at_least("limits.brackets", self.brackets, 1)
        _at_least("limits.n_trials", self.n_trials, 1)
        _at_least("limits.env_steps", self.env_steps, 1)
        _at_least("limits.wall_time_s", self.wall_time_s, 0, strict=True)
        _choice("limits.on_exhaustion", self.on_exhaustion, ("drain", "cancel"))


@dataclass
class FailureConf:
    """What a failed job (exception, NaN/inf, killed, timed out) becomes."""

    max_retries: int = 1
    failed_value: str = "worst"  # "worst" seen so far, or a number (in the task's raw units)
    max_failure_rate: float = 0.25  # abort the sweep when failed trials exceed this share ...
    min_trials: int = 4  # ... of at least this many finished trials

    def __post_init__(self) -> None:
        _at_least("failure.max_retries", self.max_retries, 0)
        _at_least("failure.min_trials", self.min_trials, 1)
        if not 0.0 <= self.max_failure_rate <= 1.0:
            raise ValueError(
                f"`hydra.sweeper.failure.max_failure_rate` is {self.max_failure_rate}; it must "
                "be in [0, 1]"
            )
        if self.failed_value != "worst":
            try:
                value = float(self.failed_value)
            except ValueError:
                raise ValueError(
                    f"`hydra.sweeper.failure.failed_value` is {self.failed_value!r}; "
                    "allowed: worst or a number"
                ) from None
            if not math.isfinite(value):  # a NaN or inf tell is journaled, then fails replay
                raise ValueError(
                    f"`hydra.sweeper.failure.failed_value` is {self.failed_value!r}; it must "
                    "be a finite number (or worst): a failed trial is told this value"
                )


@dataclass
class DEConf:
    """Differential evolution inside the Hyperband brackets (DEHB)."""

    mutation_factor: float = 0.2
    crossover_prob: float = 0.5
    strategy: str = "rand1_bin"  # the protocol's; the only one implemented

    def __post_init__(self) -> None:
        _at_least("de.mutation_factor", self.mutation_factor, 0, strict=True)
        if not 0.0 <= self.crossover_prob <= 1.0:
            raise ValueError(
                f"`hydra.sweeper.de.crossover_prob` is {self.crossover_prob}; it must be in [0, 1]"
            )
        _choice("de.strategy", self.strategy, ("rand1_bin",))


@dataclass
class PackConf:
    """Trials packed into one job: the task's `function` trains their runs in one process.

    A job then holds the waiting runs of up to `size` trials of one budget whose `static`
    parameters are equal (what the task cannot train together in one program, say a network
    width); each member keeps its own job number, folder and outcome.
    """

    size: int = 1  # trials a job; 1: one job a run, as without packing
    # "module:function" the task declares: called in the job with every member's (task config,
    # Hydra config) and returns one task return (or exception) per member, in order
    function: str | None = None
    static: list[str] = field(default_factory=list)  # search-space keys equal within a pack

    def __post_init__(self) -> None:
        _at_least("pack.size", self.size, 1)
        if self.size > 1 and (self.function is None or ":" not in self.function):
            raise ValueError(
                f"`hydra.sweeper.pack.size` is {self.size} but `hydra.sweeper.pack.function` "
                f"is {self.function!r}; a packed job needs the task's 'module:function' that "
                "trains several configurations in one process"
            )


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
    # true: jobs run in n_workers long-lived local processes that keep the task's imports and
    # compiled programs from job to job (`_pool`); with a local launcher only
    warm_workers: bool = False
    mode: str = "auto"  # auto: async with a submitit launcher, else batch; async; batch
    max_batch_size: int | None = None  # batch mode: jobs per launcher call
    poll_interval_s: float = 0.2
    resume: bool = False
    # a resume whose task config (composed, without hydra) differs from the sweep's: refused
    # naming the key, unless accepted knowingly (the new config is journaled from then on)
    accept_changed_config: bool = False
    dry_run: bool = False  # write and print the fidelity schedule, launch nothing
    # the incumbent: the best trial at the full budget, or at any fidelity (the study's rule)
    incumbent: str = "full_budget"
    random_weights: dict[str, Any] = field(
        default_factory=dict
    )  # drawn per configuration (DEHB/RS)
    failed_fitness: float = math.inf  # internal fitness told for failures when no value was seen
    # "module:function" the task declares; called with the composed config of the first trial
    # before any job starts (its exception ends the sweep there); the sweeper imports no task
    validate_task: str | None = None
    # earlier sweep dirs or YAML files of configurations that seed the first trials, best
    # first (`_warm_start.py`); the configurations themselves go into the journal header
    warm_start: list[str] = field(default_factory=list)
    pack: PackConf = field(default_factory=PackConf)

    def __post_init__(self) -> None:
        _choice("direction", self.direction, ("minimize", "maximize"))
        _choice("mode", self.mode, ("auto", "async", "batch"))
        _choice("incumbent", self.incumbent, ("full_budget", "any_fidelity"))
        _at_least("n_workers", self.n_workers, 1)
        _at_least("max_batch_size", self.max_batch_size, 1)
        _at_least("poll_interval_s", self.poll_interval_s, 0)
        if self.poll_interval_s > MAX_POLL_INTERVAL_S:  # the driver sleeps this long when idle
            raise ValueError(
                f"`hydra.sweeper.poll_interval_s` is {self.poll_interval_s}; it must be <= "
                f"{MAX_POLL_INTERVAL_S:g} (an idle driver sleeps that long between polls)"
            )
        limits = self.limits
        if all(v is None for v in (limits.brackets, limits.n_trials, limits.env_steps)) and (
            limits.wall_time_s is None
        ):
            raise ValueError(
                "an endless sweep: set one of hydra.sweeper.limits.brackets, n_trials, "
                "env_steps or wall_time_s"
            )
        if self.validate_task is not None and ":" not in self.validate_task:
            raise ValueError(
                f"`hydra.sweeper.validate_task` is {self.validate_task!r}; it must be "
                "'module:function'"
            )

    @property
    def sign(self) -> float:
        """Internal fitness = sign * raw value (DEHB minimises)."""
        return 1.0 if self.direction == "minimize" else -1.0

    @property
    def workers(self) -> int:
        """Jobs in flight at once: `n_workers`, else every core of the driver's machine."""
        return self.n_workers or os.cpu_count() or 1


@dataclass
class DEHBSweeperConf(SweeperConf):
    """DEHB: DE on Hyperband brackets (eta 3, rungs max/9, max/3, max)."""

    _target_: str = "hydra_plugins.hpo_rs_sweeper.sweeper.DEHBSweeper"
    de: DEConf = field(default_factory=DEConf)


@dataclass
class RandomSweeperConf(SweeperConf):
    """Random search at the full budget with DEHB's accounting."""

    _target_: str = "hydra_plugins.hpo_rs_sweeper.sweeper.RandomSweeper"


def typed_conf(algorithm: str, conf: DictConfig | dict[str, Any]) -> SweeperConf:
    """The sweeper config as its dataclass: merged onto the schema, resolved, validated.

    The schema is the optimiser's (`_optimizers.OPTIMIZERS`, which holds these two and any
    registered later); imported here, not at the top, as the registry imports this module.
    """
    from hydra_plugins.hpo_rs_sweeper._optimizers import optimizer_entry

    named = optimizer_entry(algorithm).schema
    schema: type[SweeperConf] = globals()[named] if isinstance(named, str) else named
    merged = OmegaConf.merge(OmegaConf.structured(schema), {"_target_": schema._target_}, conf)
    typed = OmegaConf.to_object(merged)
    assert isinstance(typed, schema)
    return typed


ConfigStore.instance().store(
    group="hydra/sweeper", name="dehb", node=DEHBSweeperConf, provider="hpo_rs"
)
ConfigStore.instance().store(
    group="hydra/sweeper", name="random", node=RandomSweeperConf, provider="hpo_rs"
)
