"""The DEHB and random-search sweepers (Hydra plugins). Heavy imports happen in `sweep`."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from hydra_plugins.hpo_rs_sweeper import config as _config  # noqa: F401  (registers the schemas)
from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger(__name__)


class _HpoRsSweeper(Sweeper):
    """Shared by DEHB and random search: the same budgets, limits, seeds, failures and files."""

    algorithm = "abstract"

    def __init__(self, **conf: Any) -> None:
        self.conf: DictConfig = OmegaConf.create({k: v for k, v in conf.items() if k != "_target_"})
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None
        self.task_function: TaskFunction | None = None
        self.launcher: Any = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        """Keep the context; the launcher is instantiated only when the sweep really launches."""
        self.config = config
        self.hydra_context = hydra_context
        self.task_function = task_function

    def sweep(self, arguments: list[str]) -> Any:
        """Run (or, with `dry_run`, only plan) the sweep."""
        from hydra_plugins.hpo_rs_sweeper._run import run_sweep

        assert (
            self.config is not None
            and self.hydra_context is not None
            and self.task_function is not None
        )
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")

        context, task, config = self.hydra_context, self.task_function, self.config

        def make_launcher() -> Any:
            return Plugins.instance().instantiate_launcher(
                hydra_context=context, task_function=task, config=config
            )

        def write_final_config(overrides: list[str]) -> None:
            """The composed task config of the fixed overrides plus the incumbent's."""
            assert self.hydra_context is not None and self.config is not None
            final = self.hydra_context.config_loader.load_sweep_config(self.config, overrides)
            with open_dict(final):
                del final["hydra"]
            from hydra_plugins.hpo_rs_sweeper._impl import write_atomic

            write_atomic(sweep_dir / "final_config.yaml", OmegaConf.to_yaml(final))

        def params_without(override: str) -> dict[str, Any]:
            """The search space composed without one command-line override."""
            from hydra_plugins.hpo_rs_sweeper._run import split_arguments

            assert self.hydra_context is not None and self.config is not None
            fixed, sweeps = split_arguments(arguments)
            rest = [f for f in fixed if f != override]
            composed = self.hydra_context.config_loader.load_sweep_config(self.config, rest)
            space = composed.hydra.sweeper.params  # a resolver's dict, or a mapping node
            if not isinstance(space, dict):
                space = OmegaConf.to_container(space, resolve=True)
            assert isinstance(space, dict)
            return {**space, **sweeps}

        return run_sweep(
            self.algorithm,
            self.conf,
            arguments,
            sweep_dir,
            make_launcher,
            write_final_config,
            task_config=self.config,
            params_without=params_without,
        )


class DEHBSweeper(_HpoRsSweeper):
    """DEHB over the search space of `hydra.sweeper.params`."""

    algorithm = "dehb"


class RandomSweeper(_HpoRsSweeper):
    """Random search at the full budget, with DEHB's accounting."""

    algorithm = "random"
