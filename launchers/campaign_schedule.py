"""The campaign's schedule: tasks side by side within their pools, one rule for all.

The real driver runs tasks in threads (`run_side_by_side`); the dry-run simulation steps the
same `Scheduler` on a simulated clock, so both start the same task at the same moment.
"""

from __future__ import annotations

import concurrent.futures
import logging
from collections.abc import Callable
from dataclasses import dataclass

log = logging.getLogger("campaign")


@dataclass(frozen=True)
class Task:
    """A unit of the campaign's schedule: it holds `slots` jobs of `pool` while it runs."""

    name: str
    kind: str  # sweep | training
    pool: str
    slots: int
    priority: float  # higher first: trainings (inf), then sweeps by expected hours
    run: Callable[[], list[Task]]  # runs it; returns the tasks it makes ready


class Scheduler:
    """Which task starts next: the one rule for the real driver and for the simulation.

    Highest priority first, as soon as its pool has room (a task bigger than its whole pool
    runs alone in it), at most `max_sweeps` sweeps at once; a finished task frees its slots
    and adds the tasks it made ready.
    """

    def __init__(self, tasks: list[Task], capacity: dict[str, float], max_sweeps: int) -> None:
        self.queue = sorted(tasks, key=lambda t: -t.priority)
        self.free = dict(capacity)
        self.max_sweeps = max_sweeps
        self.running: list[Task] = []

    def start(self) -> list[Task]:
        """The tasks that start now (taken from the queue, their slots taken)."""
        started = []
        for task in list(self.queue):
            n_sweeps = sum(t.kind == "sweep" for t in self.running)
            if task.kind == "sweep" and self.max_sweeps and n_sweeps >= self.max_sweeps:
                continue
            alone = not any(t.pool == task.pool for t in self.running)
            if self.free[task.pool] >= task.slots or alone:
                self.queue.remove(task)
                self.free[task.pool] -= task.slots
                self.running.append(task)
                started.append(task)
        return started

    def finish(self, task: Task, ready: list[Task]) -> None:
        """`task` ended and made `ready` runnable."""
        self.running.remove(task)
        self.free[task.pool] += task.slots
        self.queue = sorted([*self.queue, *ready], key=lambda t: -t.priority)

    @property
    def done(self) -> bool:
        """Nothing queued, nothing running."""
        return not self.queue and not self.running


def run_side_by_side(tasks: list[Task], capacity: dict[str, float], max_sweeps: int) -> None:
    """Run tasks in threads as the Scheduler says; the driver itself only waits."""
    scheduler = Scheduler(tasks, capacity, max_sweeps)
    running: dict[concurrent.futures.Future[list[Task]], Task] = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=256) as executor:
        while not scheduler.done:
            for task in scheduler.start():
                running[executor.submit(task.run)] = task
                free = scheduler.free[task.pool]
                log.info("started %s (%s pool: %g free)", task.name, task.pool, free)
            done, _ = concurrent.futures.wait(
                running, return_when=concurrent.futures.FIRST_COMPLETED
            )
            for future in done:
                scheduler.finish(running.pop(future), future.result())
