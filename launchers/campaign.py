"""The experiment campaign: optimisation runs per experiment cell, then evaluation trainings.

`python -m launchers.campaign --preset smoke` runs, for every selected cell (environment x
algorithm x objective x experiment), one DEHB sweep per optimisation seed through
`python -m hpo_rs ... -m` (side by side, within the preset's pools), retrains each sweep's final
incumbent on every evaluation seed at the full budget as soon as the sweep is done, trains the
baseline (base/base) on the evaluation seeds. Each training and sweep folder gets a manifest
entry (`campaign_entry.json`: cell, optimisation seed, evaluation seed, record); at the end
`python -m analysis collect` rebuilds `evaluations.csv` and `incumbents.csv` from every record
under `--out` (analysis owns the results format: `make tables RESULTS=<out>` reads the folder
itself). It knows no RL: it composes command lines, reads the sweeper's result file for the
incumbent's overrides, never a record's fields, and never imports `hpo_rs` or `analysis`.

Resumable: a finished sweep (its `campaign_done.json` marker) is skipped, an unfinished one is
resumed (`hydra.sweeper.resume=true`), a training with a record is not rerun. Several drivers
may share one `--out` (for example with different `--only`): every sweep and training folder
is locked while a driver works on it, and another driver leaves it alone. A failed training is
logged in `failures.jsonl` with its command and error, never dropped silently; the campaign
goes on and exits non-zero.

What runs comes from `launchers.campaign_plan` (preset, cells, trainings; no process starts
there), in the order of `launchers.campaign_schedule` (the one scheduling rule, shared with the
dry-run simulation); this module runs it.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra_plugins.hpo_rs_sweeper.files import (  # the sweeper's own
    SweepLockedError,
    sweep_lock,
    write_atomic,
)
from omegaconf import OmegaConf

from launchers.campaign_plan import (
    CONF,
    ENTRY,
    WORKERS,
    CampaignError,
    Cell,
    Preset,
    Training,
    cells,
    expected_hours,
    load_preset,
    task_command,
)
from launchers.campaign_processes import Children, tail, wait_for_arrays_left_running
from launchers.campaign_schedule import Task, run_side_by_side

log = logging.getLogger("campaign")

DONE = "campaign_done.json"
LOCK = ".campaign.lock"  # held by the driver working on a folder


@dataclass
class CampaignTally:
    """What the campaign did: its summary line and exit code (a job's outcome is the sweeper's)."""

    sweeps_run: int = 0
    sweeps_skipped: int = 0
    left_to_others: int = 0  # folders another driver was working on
    trainings_run: int = 0
    trainings_skipped: int = 0
    failures: list[dict[str, Any]] = field(default_factory=list)


class Campaign:
    """Runs a preset's cells into `out`, resumably."""

    def __init__(self, preset: Preset, out: Path, selected: list[Cell]) -> None:
        self.preset = preset
        self.out = out
        self.cells = selected
        self.tally = CampaignTally()
        self.lock = threading.Lock()  # tasks run in threads: counters and lists under it
        self.children = Children()

    def sweep_dir(self, cell: Cell, seed: int) -> Path:
        """Where the optimisation run with `seed` of `cell` lives."""
        return self.out / "sweeps" / cell.folder / f"run_{seed}"

    @contextlib.contextmanager
    def claim(self, folder: Path) -> Iterator[bool]:
        """Hold `folder` for this driver while it works there; False: another driver does."""
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(sweep_lock(folder, LOCK, lock_folder=False))  # the sweep's own
            except SweepLockedError as err:
                log.info("left to another driver: %s", err)
                with self.lock:
                    self.tally.left_to_others += 1
                yield False
                return
            yield True

    def sweep(self, cell: Cell, seed: int) -> Path | None:
        """Run (or resume, or skip) one optimisation run; its sweep dir, or None.

        None: it failed, or another driver runs it (and then its evaluations too).
        """
        folder = self.sweep_dir(cell, seed)
        if (folder / DONE).is_file():
            with self.lock:
                self.tally.sweeps_skipped += 1
            return folder
        with self.claim(folder) as mine:
            return self._run_sweep(cell, seed, folder) if mine else None

    def _run_sweep(self, cell: Cell, seed: int, folder: Path) -> Path | None:
        if (folder / DONE).is_file():  # finished by another driver just before we claimed it
            return folder
        write_atomic(folder / ENTRY, json.dumps(cell.entry("sweep", seed, None)))
        resume = (folder / "sweeper_events.jsonl").is_file()
        command = task_command(
            [
                *cell.overrides(self.preset.budget),
                *self.preset.overrides,
                f"hydra/launcher={self.preset.launcher}",
                f"{WORKERS}{self.sweep_slots()}",
                *(o for o in self.preset.sweep_overrides if not o.startswith(WORKERS)),
                f"hydra.sweeper.seed={seed}",
                f"hydra.sweep.dir={folder}",
                *(["hydra.sweeper.resume=true"] if resume else []),
            ],
            multirun=True,
        )
        log.info(
            "%s sweep %s run %d: %s", "resuming" if resume else "starting", cell.label, seed, folder
        )
        start = time.time()
        status = self.children.run(command, folder.parent / f"run_{seed}.log")
        if self.children.stopping:
            return None  # interrupted: resumed by the next run, not a failure
        with self.lock:
            self.tally.sweeps_run += 1
        results = folder / "optimization_results.yaml"
        if status != 0 or not results.is_file():
            self._fail("sweep", cell, seed, None, command, folder.parent / f"run_{seed}.log")
            return None
        write_atomic(
            folder / DONE,
            json.dumps({"finished_at": time.time(), "wall_s": time.time() - start}),
        )
        return folder

    def incumbent_overrides(self, sweep_dir: Path) -> list[str]:
        """The final incumbent's overrides (its searched and random values), at the full budget."""
        results = OmegaConf.to_container(OmegaConf.load(sweep_dir / "optimization_results.yaml"))
        assert isinstance(results, dict)
        fidelity = OmegaConf.load(sweep_dir / "multirun.yaml").hydra.sweeper.fidelity.key
        return [o for o in results["overrides"] if o.split("=", 1)[0] not in (fidelity, "seed")]

    def evaluation_trainings(
        self, cell: Cell, opt_seed: int | None, incumbent: list[str]
    ) -> list[Training]:
        """The evaluation trainings of one optimisation run (or of the baseline: None)."""
        base = [*cell.overrides(self.preset.budget), *self.preset.overrides]
        base += list(self.preset.training_overrides)
        run = "baseline" if opt_seed is None else f"run_{opt_seed}"
        group_dir = self.out / "evaluations" / cell.folder / run
        overrides = [*[o for o in base if not o.startswith("search=")], *incumbent]
        return [
            Training(cell, opt_seed, eval_seed, overrides, group_dir)
            for eval_seed in self.preset.evaluation_seeds
        ]

    def train(self, training: Training) -> None:
        """One evaluation training in a subprocess of this machine.

        Unless another driver holds its folder, or finished it meanwhile.
        """
        with self.claim(training.run_dir) as mine:
            if mine and not training.record.is_file():
                self._train(training)

    def _train(self, training: Training) -> None:
        command = task_command(
            [
                *training.overrides,
                f"seed={training.evaluation_seed}",
                f"hydra.run.dir={training.run_dir}",
            ]
        )
        status = self.children.run(command, training.run_dir / "training.log")
        if self.children.stopping:
            return
        with self.lock:
            self.tally.trainings_run += 1
        if status != 0 or not training.record.is_file():
            self._fail_training(training, command, training.run_dir / "training.log")

    def train_array(self, group: list[Training]) -> None:
        """An optimisation run's evaluation trainings as one job array of the launcher.

        One Hydra multirun over the evaluation seeds (the basic sweeper), so the launcher
        (hydra-submitit-launcher) submits them as one SLURM array with its time limit and
        resources; each seed writes into its own `seed_<s>` folder, as locally.
        """
        with self.claim(group[0].group_dir) as mine:
            if mine and wait_for_arrays_left_running(group[0].group_dir):
                log.info("re-attached to the array a stopped driver left in %s", group[0].group_dir)
            pending = [t for t in group if not t.record.is_file()]
            if mine and pending:
                self._train_array(pending)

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
        self.children.run(command, log_path)
        if self.children.stopping:
            return
        with self.lock:
            self.tally.trainings_run += len(group)
        for training in group:
            if not training.record.is_file():
                self._fail_training(training, command, log_path)

    def _fail_training(self, training: Training, command: list[str], log_path: Path) -> None:
        self._fail(
            "training",
            training.cell,
            training.optimisation_seed,
            training.evaluation_seed,
            command,
            log_path,
        )

    def _fail(
        self,
        kind: str,
        cell: Cell,
        opt_seed: int | None,
        eval_seed: int | None,
        command: list[str],
        log_path: Path,
    ) -> None:
        failure = {
            "time": time.time(),
            "kind": kind,
            "cell": cell.label,
            "optimisation_seed": opt_seed,
            "evaluation_seed": eval_seed,
            "command": command,
            "log": str(log_path),
            "log_tail": tail(log_path),
        }
        with self.lock, (self.out / "failures.jsonl").open("a") as handle:
            self.tally.failures.append(failure)
            handle.write(json.dumps(failure) + "\n")
        log.error("%s failed: %s (see %s)", kind, cell.label, log_path)

    def pool(self, cell: Cell) -> str:
        """The pool a cell's jobs count against."""
        trainer = OmegaConf.load(CONF / "env" / f"{cell.env}.yaml").trainer
        return "gpu" if self.preset.launcher == "slurm_gpu" and trainer == "brax" else "cpu"

    def capacity(self) -> dict[str, float]:
        """Jobs in flight per pool: the preset's, else the cores locally, else no limit."""
        local = float(self.preset.workers or os.cpu_count() or 1)
        default = local if self.preset.launcher == "local" else math.inf
        return {pool: float(n) if n else default for pool, n in self.preset.pools.items()}

    def _sweep_task(self, cell: Cell, seed: int, slots: int) -> Task:
        def run() -> list[Task]:
            folder = self.sweep(cell, seed)
            if folder is None:
                return []
            return self._training_tasks(
                self.evaluation_trainings(cell, seed, self.incumbent_overrides(folder))
            )

        return Task(
            f"sweep {cell.label} run {seed}",
            "sweep",
            self.pool(cell),
            slots,
            expected_hours(cell, self.preset),
            run,
        )

    def _training_tasks(self, trainings: list[Training]) -> list[Task]:
        """Trainings to run: one task each locally, one array per group on a cluster."""
        for training in trainings:
            training.write_entry()
        pending = [t for t in trainings if not t.record.is_file()]  # resume: records are final
        with self.lock:
            self.tally.trainings_skipped += len(trainings) - len(pending)
        if not pending:
            return []
        pool = self.pool(pending[0].cell)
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

    def _train_task(self, training: Training) -> list[Task]:
        self.train(training)
        return []

    def _array_task(self, group: list[Training]) -> list[Task]:
        self.train_array(group)
        return []

    def run(self) -> CampaignTally:
        """Every sweep side by side within the pools, then the table.

        Longest expected sweep first (the critical path); each optimisation run's evaluation
        trainings as soon as its sweep is done; the baselines' at once.
        """
        self.out.mkdir(parents=True, exist_ok=True)
        write_atomic(
            self.out / "campaign.yaml", OmegaConf.to_yaml(OmegaConf.structured(self.preset))
        )
        tasks: list[Task] = []
        for cell in self.cells:
            if cell.experiment == "base/base":
                tasks += self._training_tasks(self.evaluation_trainings(cell, None, []))
            else:
                slots = self.sweep_slots()
                tasks += [self._sweep_task(cell, s, slots) for s in self.preset.optimisation_seeds]
        run_side_by_side(tasks, self.capacity(), self.preset.max_sweeps)
        self.collect()
        return self.tally

    def collect(self) -> None:
        """Rebuild the tables from every record under `out` (analysis owns their format)."""
        command = [sys.executable, "-m", "analysis", "collect", "--input", str(self.out)]
        log_path = self.out / "collect.log"
        if self.children.run(command, log_path) != 0 and not self.children.stopping:
            log.error("the tables could not be rebuilt: %s", tail(log_path, 5))
            self.tally.failures.append({"kind": "tables", "log": str(log_path)})

    def sweep_slots(self) -> int:
        """Jobs each sweep keeps in flight: `hydra.sweeper.n_workers` if the preset sets it."""
        for override in self.preset.sweep_overrides:
            if override.startswith(WORKERS):
                return int(override.removeprefix(WORKERS))
        return self.preset.sweep_workers


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line, run the campaign, print a summary; non-zero on failures."""
    parser = argparse.ArgumentParser(prog="python -m launchers.campaign", description=__doc__)
    parser.add_argument("--preset", default="smoke", help="conf/campaign/<name>.yaml or a path")
    parser.add_argument("--out", type=Path, default=Path("outputs/campaign"))
    parser.add_argument(
        "--only", action="append", default=[], help="glob over env/algo/objective/hpo/rpo"
    )
    parser.add_argument(
        "--exclude", action="append", default=[], help="glob over env/algo/objective/hpo/rpo"
    )
    parser.add_argument("--dry-run", action="store_true", help="list the cells and stop")
    parser.add_argument(
        "--simulate",
        metavar="cpu=N,gpu=M",
        help="with --dry-run: simulate the whole campaign on a cluster with these job slots",
    )
    parser.add_argument("set", nargs="*", help="preset overrides, key=value (OmegaConf dotlist)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    try:
        preset = load_preset(args.preset, args.set)
        selected = cells(preset, args.only, args.exclude)
    except CampaignError as err:
        parser.error(str(err))
    n_opt = sum(c.experiment != "base/base" for c in selected) * len(preset.optimisation_seeds)
    n_train = sum(
        (1 if c.experiment == "base/base" else len(preset.optimisation_seeds)) for c in selected
    ) * len(preset.evaluation_seeds)
    lines = [f"campaign {preset.name}: {len(selected)} cells, {n_opt} sweeps, {n_train} trainings"]
    lines += [
        f"  {cell.label}"
        + (
            ""
            if cell.experiment == "base/base"
            else f"  (~{expected_hours(cell, preset):.1f} h a sweep, "
            f"{preset.sweep_workers} worker(s))"
        )
        for cell in selected
    ]
    sys.stdout.write("\n".join(lines) + "\n")
    if args.simulate and not args.dry_run:
        parser.error("--simulate goes with --dry-run")
    if args.simulate:
        from launchers.simulation import parse_pools, simulate

        try:
            report, _ = simulate(preset, selected, parse_pools(args.simulate))
        except CampaignError as err:
            parser.error(str(err))
        sys.stdout.write(report + "\n")
    if args.dry_run:
        return 0
    campaign = Campaign(preset, args.out, selected)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, campaign.children.stop)
    tally = campaign.run()
    if campaign.children.stopping:
        sys.stdout.write(
            f"campaign {preset.name} stopped by {campaign.children.stopping}: its sweeps "
            "journaled where they were; rerun the same command to resume\n"
        )
        return 130
    sys.stdout.write(
        f"campaign {preset.name} in {args.out}: sweeps {tally.sweeps_run} run, "
        f"{tally.sweeps_skipped} already done; trainings {tally.trainings_run} run, "
        f"{tally.trainings_skipped} already done; {tally.left_to_others} folder(s) left to "
        f"another driver; {len(tally.failures)} failed (failures.jsonl); tables from every "
        f"record under {args.out}: {args.out / 'evaluations.csv'}\n"
    )
    return 1 if tally.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
