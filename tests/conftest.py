"""Shared fixtures: the composed config through Hydra's compose API, on real conf/ files."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"

os.environ.setdefault("WANDB_MODE", "disabled")


@pytest.fixture
def compose_config() -> Iterator[Any]:
    """Compose `conf/config.yaml` with overrides; returns the resolved plain mapping."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):

        def _compose(*overrides: str) -> dict[str, Any]:
            cfg = compose(config_name="config", overrides=list(overrides))
            return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]

        yield _compose
    GlobalHydra.instance().clear()


def _compose_hydra_node(node: str) -> Iterator[Any]:
    from hpo_rs import resolvers

    resolvers.register()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):

        def _compose(*overrides: str) -> dict[str, Any]:
            cfg = compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
            return OmegaConf.to_container(cfg.hydra[node], resolve=True)  # type: ignore[return-value]

        yield _compose
    GlobalHydra.instance().clear()


@pytest.fixture
def compose_sweeper() -> Iterator[Any]:
    """Compose with overrides; returns the resolved `hydra.sweeper` mapping."""
    yield from _compose_hydra_node("sweeper")


@pytest.fixture
def compose_launcher() -> Iterator[Any]:
    """Compose with overrides; returns the resolved `hydra.launcher` mapping."""
    yield from _compose_hydra_node("launcher")
