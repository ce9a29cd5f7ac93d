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
dry-run simulation). This module runs the sweeps; `launchers.campaign_trainings` the
evaluation trainings; `launchers.campaign_driver` holds what their tasks share.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hydra_plugins.hpo_rs_sweeper.files import write_atomic  # the sweeper's own
from omegaconf import OmegaConf

from launchers.campaign_driver import CampaignTally, Driver
from launchers.campaign_plan import (
    ENTRY,
    WORKERS,
    CampaignError,
    Cell,
    Preset,
    cells,
    expected_hours,
    load_preset,
    pool_of,
    task_command,
)
from launchers.campaign_processes import tail
from launchers.campaign_schedule import Task, run_side_by_side
from launchers.campaign_trainings import EvaluationTrainings, incumbent_overrides

log = logging.getLogger("campaign")

DONE = "campaign_done.json"


class Campaign:
    """Runs a preset's cells into `out`, resumably: its sweeps here, then their trainings."""

    def __init__(self, preset: Preset, out: Path, selected: list[Cell]) -> None:
        self.preset = preset
        self.out = out
        self.cells = selected
        self.driver = Driver(out)
        self.trainings = EvaluationTrainings(preset, self.driver)

    def sweep_dir(self, cell: Cell, seed: int) -> Path:
        """Where the optimisation run with `seed` of `cell` lives."""
        return self.out / "sweeps" / cell.folder / f"run_{seed}"

    def sweep(self, cell: Cell, seed: int) -> Path | None:
        """Run (or resume, or skip) one optimisation run; its sweep dir, or None.

        None: it failed, or another driver runs it (and then its evaluations too).
        """
        folder = self.sweep_dir(cell, seed)
        if (folder / DONE).is_file():
            self.driver.count(sweeps_skipped=1)
            return folder
        with self.driver.claim(folder) as mine:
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
        log_path = folder.parent / f"run_{seed}.log"
        status = self.driver.children.run(command, log_path)
        if self.driver.children.stopping:
            return None  # interrupted: resumed by the next run, not a failure
        self.driver.count(sweeps_run=1)
        if status != 0 or not (folder / "optimization_results.yaml").is_file():
            self.driver.fail("sweep", cell, (seed, None), command, log_path)
            return None
        write_atomic(
            folder / DONE,
            json.dumps({"finished_at": time.time(), "wall_s": time.time() - start}),
        )
        return folder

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
            incumbent = incumbent_overrides(folder)
            return self.trainings.tasks(self.trainings.of_run(cell, seed, incumbent))

        return Task(
            f"sweep {cell.label} run {seed}",
            "sweep",
            pool_of(cell, self.preset),
            slots,
            expected_hours(cell, self.preset),
            run,
        )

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
                tasks += self.trainings.tasks(self.trainings.of_run(cell, None, []))
            else:
                slots = self.sweep_slots()
                tasks += [self._sweep_task(cell, s, slots) for s in self.preset.optimisation_seeds]
        run_side_by_side(tasks, self.capacity(), self.preset.max_sweeps)
        self.collect()
        return self.driver.tally

    def collect(self) -> None:
        """Rebuild the tables from every record under `out` (analysis owns their format)."""
        command = [sys.executable, "-m", "analysis", "collect", "--input", str(self.out)]
        log_path = self.out / "collect.log"
        children = self.driver.children
        if children.run(command, log_path) != 0 and not children.stopping:
            log.error("the tables could not be rebuilt: %s", tail(log_path, 5))
            self.driver.tally.failures.append({"kind": "tables", "log": str(log_path)})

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
    children = campaign.driver.children
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, children.stop)
    tally = campaign.run()
    if children.stopping:
        sys.stdout.write(
            f"campaign {preset.name} stopped by {children.stopping}: its sweeps "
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
