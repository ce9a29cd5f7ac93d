"""The optimiser seam: the protocol every optimiser meets, and the registry that names them.

A sweep asks its optimiser for trials, tells it their fitness (lower is better), asks which
budget comes next and which trial is the incumbent: nothing else. `OPTIMIZERS[name]` says how
to build one for a plan (`make`), how many trials it runs when the limits name none
(`trial_limit`), what a sweep of it costs under its limits (`cost`: the dry run's total and the
ETA), what of its settings a resume must match (`header`), the config schema it reads, and
whether it takes a warm start (`warm_start`: seeds a built one with configurations to ask
first; None, and a sweep that names one is refused at its plan).
`register_optimizer` adds one from anywhere (a test module registers a third), with no change
to this package.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from ConfigSpace import ConfigurationSpace
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._random_search import RandomSearch
from hydra_plugins.hpo_rs_sweeper._trials import Best, Trial
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf


class Optimizer(Protocol):
    """What the loop needs of an optimiser.

    Its random choices come from its own seeded generator inside `ask` (`tell` draws
    nothing), so replaying the asks and tells rebuilds it exactly (resume).
    """

    name: str  # as `optimization_results.yaml` names it
    trials: dict[int, Trial]

    def ask(self) -> Trial | None:
        """The next trial, or None when nothing can run before more results arrive."""
        ...

    def tell(self, trial_id: int, fitness: float) -> None:
        """A trial's fitness (lower is better; inf for a failure with no value)."""
        ...

    def next_budget(self) -> int | None:
        """The budget the next `ask` would have, without asking (None: nothing now)."""
        ...

    def incumbent(self, any_fidelity: bool = False) -> Best | None:
        """The best trial at the full budget, or at any fidelity."""
        ...


def _no_limit(schedule: Schedule, conf: SweeperConf) -> int | None:
    return conf.limits.n_trials


def _nothing(conf: SweeperConf) -> dict[str, Any]:
    return {}


@dataclass(frozen=True)
class OptimizerEntry:
    """How the sweep builds, plans and fingerprints one kind of optimiser."""

    make: Callable[[ConfigurationSpace, Schedule, SweeperConf, int | None], Optimizer]
    cost: Callable[[Schedule, SweeperConf, int | None, int], dict[str, Any]]
    # the config dataclass, or the name of one in config.py: Hydra's plugin scan executes
    # config.py again, and a class taken from it earlier no longer merges with its own fields
    schema: type[SweeperConf] | str = "SweeperConf"
    trial_limit: Callable[[Schedule, SweeperConf], int | None] = _no_limit
    header: Callable[[SweeperConf], dict[str, Any]] = field(default=_nothing)
    # (built optimiser, the configurations' vectors in [0, 1]^d) -> None: asked first, in order
    warm_start: Callable[[Any, list[npt.NDArray[np.float64]]], None] | None = None


OPTIMIZERS: dict[str, OptimizerEntry] = {}


def register_optimizer(name: str, entry: OptimizerEntry) -> None:
    """Make `name` an optimiser a sweep can run (`run_sweep(name, ...)`, `plan(name, ...)`)."""
    OPTIMIZERS[name] = entry


def optimizer_entry(name: str) -> OptimizerEntry:
    """The registered entry of `name`; a ValueError listing the known ones otherwise."""
    if name not in OPTIMIZERS:
        raise ValueError(f"unknown optimiser {name!r}; registered: {', '.join(sorted(OPTIMIZERS))}")
    return OPTIMIZERS[name]


# ---- the two of the study ----------------------------------------------------------------


def _make_dehb(
    space: ConfigurationSpace, schedule: Schedule, conf: SweeperConf, n_trials: int | None
) -> Optimizer:
    de = getattr(conf, "de")  # noqa: B009 (by attribute: Hydra's scan re-executes config.py)
    return DEHB(
        space,
        schedule,
        conf.seed,
        mutation_factor=de.mutation_factor,
        crossover_prob=de.crossover_prob,
        max_brackets=conf.limits.brackets,
    )


def _dehb_cost(
    schedule: Schedule, conf: SweeperConf, n_trials: int | None, n_seeds: int
) -> dict[str, Any]:
    brackets = conf.limits.brackets
    if brackets is None:
        return {}
    steps = sum(schedule.bracket_steps(schedule.bracket_s(i)) for i in range(brackets))
    return {
        "n_brackets": brackets,
        "total_full_budget_equivalents": schedule.total_full_budget_equivalents(brackets),
        "total_env_steps": steps * n_seeds,
    }


def _make_random(
    space: ConfigurationSpace, schedule: Schedule, conf: SweeperConf, n_trials: int | None
) -> Optimizer:
    return RandomSearch(space, schedule, conf.seed, max_trials=n_trials)


def _random_trials(schedule: Schedule, conf: SweeperConf) -> int | None:
    """The trial limit, or as many full-budget trials as the bracket limit would cost DEHB."""
    if conf.limits.n_trials is None and conf.limits.brackets is not None:
        return round(schedule.total_full_budget_equivalents(conf.limits.brackets))
    return conf.limits.n_trials


def _random_cost(
    schedule: Schedule, conf: SweeperConf, n_trials: int | None, n_seeds: int
) -> dict[str, Any]:
    if n_trials is None:
        return {}
    return {
        "n_trials": n_trials,
        "total_full_budget_equivalents": float(n_trials),
        "total_env_steps": n_trials * schedule.budgets[-1] * n_seeds,
    }


register_optimizer(
    "dehb",
    OptimizerEntry(
        _make_dehb,
        _dehb_cost,
        "DEHBSweeperConf",
        header=lambda conf: {"de": vars(getattr(conf, "de"))},  # noqa: B009
        warm_start=DEHB.warm_start,
    ),
)
register_optimizer(
    "random",
    OptimizerEntry(
        _make_random,
        _random_cost,
        "RandomSweeperConf",
        trial_limit=_random_trials,
        header=lambda conf: {"de": None},  # the journals' header has always held the key
        warm_start=RandomSearch.warm_start,
    ),
)
