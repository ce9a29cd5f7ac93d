"""The one place that maps `env.trainer` to a trainer adapter and its checks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hpo_rs.algos.base import Trainer
from hpo_rs.algos.checks import check_brax, check_sbx
from hpo_rs.spec import Hyperparameters
from hpo_rs.typed import ConfigError


def _sbx() -> Trainer:
    from hpo_rs.algos.sbx_trainer import SbxTrainer  # heavy (JAX); import on demand

    return SbxTrainer()


def _brax() -> Trainer:
    from hpo_rs.algos.brax_trainer import BraxTrainer  # heavy (JAX, Brax); import on demand

    return BraxTrainer()


@dataclass(frozen=True)
class TrainerEntry:
    """A trainer family: how to build it, and what it refuses before building anything."""

    make: Callable[[], Trainer]
    check: Callable[[Hyperparameters], None]


TRAINERS: dict[str, TrainerEntry] = {
    "sbx": TrainerEntry(_sbx, check_sbx),
    "brax": TrainerEntry(_brax, check_brax),
}


def trainer_entry(name: str) -> TrainerEntry:
    """The entry of `env.trainer`.

    Raises:
        ConfigError: for an unknown trainer, listing the known ones.
    """
    if name not in TRAINERS:
        raise ConfigError(f"`env.trainer` is {name!r}; allowed: {', '.join(TRAINERS)}")
    return TRAINERS[name]


def make_trainer(name: str) -> Trainer:
    """The trainer adapter for `env.trainer` (see `trainer_entry`)."""
    return trainer_entry(name).make()
