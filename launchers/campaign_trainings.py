"""A campaign's evaluation trainings: planned from a finished sweep, then run as tasks.

Each optimisation run's final incumbent (read from the sweeper's `optimization_results.yaml`,
never from a record) is retrained on every evaluation seed at the full budget; the baseline
(base/base) trains its defaults. Locally each training is one task of one core; on a cluster
an optimisation run's trainings are one job array of the launcher. A training with a record
is never rerun; a failed one is logged by the driver and the campaign goes on.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from pathlib import Path

from omegaconf import OmegaConf

from launchers.campaign_driver import Driver
from launchers.campaign_plan import Cell, Preset, Training, pool_of, task_command
from launchers.campaign_processes import wait_for_arrays_left_running
from launchers.campaign_schedule import Task

log = logging.getLogger("campaign")


def incumbent_overrides(sweep_dir: Path) -> list[str]:
    """The final incumbent's overrides (its searched and random values), at the full budget."""
    results = OmegaConf.to_container(OmegaConf.load(sweep_dir / "optimization_results.yaml"))
    assert isinstance(results, dict)
    fidelity = OmegaConf.load(sweep_dir / "fidelity_schedule.yaml").fidelity_key  # resolved
    return [o for o in results["overrides"] if o.split("=", 1)[0] not in (fidelity, "seed")]


class EvaluationTrainings:
    """Plans and runs the evaluation trainings of a preset's cells into `driver.out`."""

    def __init__(self, preset: Preset, driver: Driver) -> None:
        self.preset = preset
        self.driver = driver

    def of_run(self, cell: Cell, opt_seed: int | None, incumbent: list[str]) -> list[Training]:
        """The evaluation trainings of one optimisation run (or of the baseline: None)."""
        preset = self.preset
        base = [*cell.overrides(preset.budget), *preset.overrides, *preset.training_overrides]
        run = "baseline" if opt_seed is None else f"run_{opt_seed}"
        group_dir = self.driver.out / "evaluations" / cell.folder / run
        overrides = [*[o for o in base if not o.startswith("search=")], *incumbent]
        return [
            Training(cell, opt_seed, eval_seed, overrides, group_dir)
            for eval_seed in preset.evaluation_seeds
        ]

    def tasks(self, trainings: list[Training]) -> list[Task]:
        """Trainings to run: one task each locally, one array per group on a cluster."""
        for training in trainings:
            training.write_entry()
        pending = [t for t in trainings if not t.record.is_file()]  # resume: records are final
        self.driver.count(trainings_skipped=len(trainings) - len(pending))
        if not pending:
            return []
        pool = pool_of(pending[0].cell, self.preset)
        if self.preset.launcher == "local":
            return [
                Task(
                    f"training {t.cell.label} {t.run_dir.parent.name} seed {t.evaluation_seed}",
                    "training",
                    pool,
                    1,
                    math.inf,
                    functools.partial(self._train_task, t),
                )
                for t in pending
            ]
        return [
            Task(
                f"array {pending[0].group_dir}",
                "training",
                pool,
                len(pending),
                math.inf,
                functools.partial(self._array_task, pending),
            )
        ]

    def train(self, training: Training) -> None:
        """One evaluation training in a subprocess of this machine.

        Unless another driver holds its folder, or finished it meanwhile.
        """
        with self.driver.claim(training.run_dir) as mine:
            if mine and not training.record.is_file():
                self._train(training)

    def train_array(self, group: list[Training]) -> None:
        """An optimisation run's evaluation trainings as one job array of the launcher.

        One Hydra multirun over the evaluation seeds (the basic sweeper), so the launcher
        (hydra-submitit-launcher) submits them as one SLURM array with its time limit and
        resources; each seed writes into its own `seed_<s>` folder, as locally.
        """
        with self.driver.claim(group[0].group_dir) as mine:
            if mine and wait_for_arrays_left_running(group[0].group_dir):
                log.info("re-attached to the array a stopped driver left in %s", group[0].group_dir)
            pending = [t for t in group if not t.record.is_file()]
            if mine and pending:
                self._train_array(pending)

    def _train_task(self, training: Training) -> list[Task]:
        self.train(training)
        return []

    def _array_task(self, group: list[Training]) -> list[Task]:
        self.train_array(group)
        return []

    def _train(self, training: Training) -> None:
        command = task_command(
            [
                *training.overrides,
                f"seed={training.evaluation_seed}",
                f"hydra.run.dir={training.run_dir}",
            ]
        )
        children = self.driver.children
        status = children.run(command, training.run_dir / "training.log")
        if children.stopping:
            return
        self.driver.count(trainings_run=1)
        if status != 0 or not training.record.is_file():
            self._fail(training, command, training.run_dir / "training.log")

    def _train_array(self, group: list[Training]) -> None:
        first = group[0]
        command = task_command(
            [
                *first.overrides,
                "seed=" + ",".join(str(t.evaluation_seed) for t in group),
                "hydra/sweeper=basic",
                "sweeper_inputs=none",
                f"hydra/launcher={self.preset.launcher}",
                f"hydra.sweep.dir={first.group_dir}",
                "hydra.sweep.subdir=seed_${seed}",
            ],
            multirun=True,
        )
        log_path = first.group_dir / f"array_{int(time.time())}.log"
        children = self.driver.children
        children.run(command, log_path)
        if children.stopping:
            return
        self.driver.count(trainings_run=len(group))
        for training in group:
            if not training.record.is_file():
                self._fail(training, command, log_path)

    def _fail(self, training: Training, command: list[str], log_path: Path) -> None:
        seeds = (training.optimisation_seed, training.evaluation_seed)
        self.driver.fail("training", training.cell, seeds, command, log_path)
