"""The one place that maps `env.trainer` to a trainer adapter."""

from __future__ import annotations

from collections.abc import Callable

from hpo_rs.algos.base import Trainer


def _sbx() -> Trainer:
    from hpo_rs.algos.sbx_trainer import SbxTrainer  # heavy (JAX); import on demand

    return SbxTrainer()


def _brax() -> Trainer:
    from hpo_rs.algos.brax_trainer import BraxTrainer  # heavy (JAX, Brax); import on demand

    return BraxTrainer()


TRAINERS: dict[str, Callable[[], Trainer]] = {"sbx": _sbx, "brax": _brax}


def make_trainer(name: str) -> Trainer:
    """The trainer adapter for `env.trainer`.

    Raises:
        KeyError: for an unknown adapter, listing the known ones.
    """
    if name not in TRAINERS:
        raise KeyError(f"unknown trainer `env.trainer={name}`; known: {', '.join(TRAINERS)}")
    return TRAINERS[name]()
