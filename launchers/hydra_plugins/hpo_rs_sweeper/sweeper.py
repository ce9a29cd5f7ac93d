"""The DEHB and random-search sweepers (Hydra plugins). Heavy imports happen in `sweep`."""

from __future__ import annotations

import logging
import sys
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

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        """Keep the context; the launcher is instantiated only when the sweep really launches."""
        self.config = config
        self.hydra_context = hydra_context
        self.task_function = task_function

    def sweep(self, arguments: list[str]) -> Any:
        """Run (or, with `dry_run`, only plan) the sweep."""
        from hydra_plugins.hpo_rs_sweeper._loop import DriverStopped, StopNow, SweepAborted
        from hydra_plugins.hpo_rs_sweeper._plan import split_arguments
        from hydra_plugins.hpo_rs_sweeper._run import run_sweep

        context, task, config = self.hydra_context, self.task_function, self.config
        assert context is not None and task is not None and config is not None

        def make_launcher() -> Any:
            return Plugins.instance().instantiate_launcher(
                hydra_context=context, task_function=task, config=config
            )

        def compose(overrides: list[str]) -> DictConfig:
            """The task config of these overrides, as a job would get it (without `hydra`)."""
            composed = context.config_loader.load_sweep_config(config, overrides)
            with open_dict(composed):
                del composed["hydra"]
            return composed

        def params_without(override: str) -> dict[str, Any]:
            """The search space composed without one command-line override."""
            fixed, sweeps = split_arguments(arguments)
            rest = [f for f in fixed if f != override]
            composed = context.config_loader.load_sweep_config(config, rest)
            space = composed.hydra.sweeper.params  # a resolver's dict, or a mapping node
            if not isinstance(space, dict):
                space = OmegaConf.to_container(space, resolve=True)
            assert isinstance(space, dict)
            return {**space, **sweeps}

        try:
            return run_sweep(
                self.algorithm,
                self.conf,
                arguments,
                Path(str(config.hydra.sweep.dir)),
                make_launcher,
                compose,
                task_config=config,
                params_without=params_without,
            )
        except (DriverStopped, StopNow, SweepAborted) as end:
            # an end the sweep chose, said in one line; a traceback would bury it (SystemExit
            # is no Exception: Hydra passes it through). 130: stopped, as by Ctrl-C
            sys.stderr.write(f"{end}\n")
            raise SystemExit(1 if isinstance(end, SweepAborted) else 130) from None


class DEHBSweeper(_HpoRsSweeper):
    """DEHB over the search space of `hydra.sweeper.params`."""

    algorithm = "dehb"


class RandomSweeper(_HpoRsSweeper):
    """Random search at the full budget, with DEHB's accounting."""

    algorithm = "random"
