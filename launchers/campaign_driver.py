"""What a campaign driver's tasks share: its children, the folders it holds, its tally.

The sweeps (`launchers.campaign`) and the evaluation trainings (`launchers.campaign_trainings`)
run as tasks in threads of one driver; each claims its folder here (another driver on the
same `--out` leaves a claimed folder alone), starts its processes through the driver's
`Children` (stopped together) and counts what it did, or logs its failure, under one lock.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra_plugins.hpo_rs_sweeper.files import SweepLockedError, sweep_lock  # the sweeper's own

from launchers.campaign_plan import Cell
from launchers.campaign_processes import Children, tail

log = logging.getLogger("campaign")

LOCK = ".campaign.lock"  # held by the driver working on a folder
FAILURES = "failures.jsonl"


@dataclass
class CampaignTally:
    """What the campaign did: its summary line and exit code (a job's outcome is the sweeper's)."""

    sweeps_run: int = 0
    sweeps_skipped: int = 0
    left_to_others: int = 0  # folders another driver was working on
    trainings_run: int = 0
    trainings_skipped: int = 0
    failures: list[dict[str, Any]] = field(default_factory=list)


class Driver:
    """One campaign driver on `out`: shared by its tasks, which run in threads."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.tally = CampaignTally()
        self.lock = threading.Lock()  # the tally and the failures file under it
        self.children = Children()

    @contextlib.contextmanager
    def claim(self, folder: Path) -> Iterator[bool]:
        """Hold `folder` for this driver while it works there; False: another driver does."""
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(sweep_lock(folder, LOCK, lock_folder=False))  # the sweep's own
            except SweepLockedError as err:
                log.info("left to another driver: %s", err)
                self.count(left_to_others=1)
                yield False
                return
            yield True

    def count(self, **done: int) -> None:
        """Add to the tally's counters, e.g. `count(trainings_run=2)`."""
        with self.lock:
            for name, n in done.items():
                setattr(self.tally, name, getattr(self.tally, name) + n)

    def fail(
        self,
        kind: str,
        cell: Cell,
        seeds: tuple[int | None, int | None],
        command: list[str],
        log_path: Path,
    ) -> None:
        """Log a failed sweep or training in `failures.jsonl` (with its log's tail); go on.

        `seeds`: its (optimisation, evaluation) seeds; None where it has none.
        """
        failure = {
            "time": time.time(),
            "kind": kind,
            "cell": cell.label,
            "optimisation_seed": seeds[0],
            "evaluation_seed": seeds[1],
            "command": command,
            "log": str(log_path),
            "log_tail": tail(log_path),
        }
        with self.lock, (self.out / FAILURES).open("a") as handle:
            self.tally.failures.append(failure)
            handle.write(json.dumps(failure) + "\n")
        log.error("%s failed: %s (see %s)", kind, cell.label, log_path)
