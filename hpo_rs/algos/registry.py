"""The one place that maps `env.trainer` to a trainer adapter and its checks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hpo_rs.algos.base import SavedPolicy, Trainer
from hpo_rs.algos.checks import check_brax, check_rejax, check_sbx
from hpo_rs.spec import Hyperparameters, RunSpec
from hpo_rs.typed import ConfigError


def _sbx() -> Trainer:
    from hpo_rs.algos.sbx_trainer import SbxTrainer  # heavy (JAX); import on demand

    return SbxTrainer()


def _brax() -> Trainer:
    from hpo_rs.algos.brax_trainer import BraxTrainer  # heavy (JAX, Brax); import on demand

    return BraxTrainer()


def _rejax() -> Trainer:
    from hpo_rs.algos.rejax_trainer import RejaxTrainer  # heavy (JAX, rejax); import on demand

    return RejaxTrainer()


def _sbx_policy(data: bytes, spec: RunSpec) -> SavedPolicy:
    from hpo_rs.algos.sbx_policy import SbxPolicy

    return SbxPolicy(data, spec)


def _brax_policy(data: bytes, spec: RunSpec) -> SavedPolicy:
    from hpo_rs.algos.brax_policy import BraxPolicy

    return BraxPolicy(data, spec)


def _rejax_policy(data: bytes, spec: RunSpec) -> SavedPolicy:
    from hpo_rs.algos.rejax_policy import RejaxPolicy

    return RejaxPolicy(data, spec)


@dataclass(frozen=True)
class TrainerEntry:
    """A trainer family: how to build it, what it refuses, how its policies are read back.

    `check` runs before anything is built; `load_policy` takes a policy file's bytes and the
    training's run spec.
    """

    make: Callable[[], Trainer]
    check: Callable[[Hyperparameters], None]
    load_policy: Callable[[bytes, RunSpec], SavedPolicy]


TRAINERS: dict[str, TrainerEntry] = {
    "sbx": TrainerEntry(_sbx, check_sbx, _sbx_policy),
    "brax": TrainerEntry(_brax, check_brax, _brax_policy),
    "rejax": TrainerEntry(_rejax, check_rejax, _rejax_policy),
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
