"""The `budget` group: its fields as written, and the per-(env, algo) lookups of its mappings.

A budget scales the baseline's step counts (`step_scale`) and sets the evaluation episodes;
each mapping is keyed `<env>_<algo>`, `<env>`, `<algo>` or `default`, the most specific wins.
What a sweep spends at this budget (seeds, brackets) is the sweeper's: `conf/sweep_budget`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TypeVar

from hpo_rs.typed import ConfigError, require

T = TypeVar("T")


@dataclass(frozen=True)
class BudgetConfig:
    """The `budget` config group as written (scales are resolved into the RunSpec)."""

    name: str
    step_scale: Mapping[str, float] = field(default_factory=lambda: {"default": 1.0})
    # Episodes per periodic / final evaluation: a number, or per `<env>_<algo>`, `<env>`,
    # `<algo>`, `default` (the paper: 128, but 20 during Wipe trainings).
    eval_episodes: int | Mapping[str, int] = 128
    final_eval_episodes: int | Mapping[str, int] = 128


def most_specific(values: Mapping[str, T], name: str, env: str, algo: str) -> tuple[str, T]:
    """The entry of a per-(env, algo) budget mapping: `<env>_<algo>`, `<env>`, `<algo>`, `default`.

    Raises:
        ConfigError: if no key applies, naming the keys it may have.
    """
    keys = (f"{env}_{algo}", env, algo, "default")
    for key in keys:
        if key in values:
            return key, values[key]
    raise ConfigError(
        f"`{name}` has no entry for {env}_{algo}; give one of "
        f"{', '.join(f'`{k}`' for k in keys)} (has: {', '.join(values)})"
    )


def resolve_step_scale(step_scale: Mapping[str, float], env: str, algo: str, budget: str) -> float:
    """The budget's scale for (env, algo) (see `most_specific`).

    Raises:
        ConfigError: if no key applies or the scale is not in (0, 1].
    """
    key, scale = most_specific(step_scale, f"budget.step_scale` of budget `{budget}", env, algo)
    require(0 < scale <= 1, f"`budget.step_scale.{key}` ({scale}) must be in (0, 1]")
    return scale


def resolve_episodes(value: int | Mapping[str, int], name: str, env: str, algo: str) -> int:
    """Evaluation episodes of (env, algo): a number or a per-(env, algo) mapping.

    Raises:
        ConfigError: if no key applies or the number is below 1.
    """
    key, n = (name, value) if isinstance(value, int) else most_specific(value, name, env, algo)
    require(n >= 1, f"`{key if key == name else f'{name}.{key}'}` ({n}) must be >= 1")
    return n
