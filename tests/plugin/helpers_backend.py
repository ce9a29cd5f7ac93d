"""An in-process backend for sweep-loop tests (imported by them, not a test module).

It runs a Python function per job with a scripted completion order, which real submitit
cannot offer; the real backends are exercised by the subprocess tests in test_sweeps.py.
"""

from __future__ import annotations

import hashlib
import math
import random
from collections.abc import Callable

from hydra_plugins.hpo_rs_sweeper._impl import Outcome, Settings


def hash_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def parse(overrides: list[str]) -> dict[str, float]:
    out = {}
    for item in overrides:
        key, value = item.split("=", 1)
        try:
            out[key] = float(value)
        except ValueError:
            pass
    return out


class FunctionBackend:
    """Each job: fn(parsed overrides, job_num) -> Outcome; finishes in a seeded random order."""

    async_ = True
    jobs_outlive_driver = False

    def __init__(
        self,
        fn: Callable[[dict[str, float], int], Outcome],
        order_seed: int | None = 0,
        max_per_poll: int = 1,
        order_by_content: bool = False,
        crash_after_polls: int | None = None,
    ) -> None:
        self.fn = fn
        self.rng = random.Random(order_seed)
        self.order_seed = order_seed
        self.max_per_poll = max_per_poll
        self.running: dict[str, tuple[list[str], int]] = {}
        self.submitted: list[tuple[list[str], int]] = []
        self.max_in_flight = 0
        self.cancelled: list[str] = []
        # order_by_content: jobs finish in an order fixed by what they run (not by job number),
        # so a resumed driver that resubmits the same jobs sees the same completion order
        self.order_by_content = order_by_content
        self.crash_after_polls = crash_after_polls
        self.polls = 0

    def submit(self, overrides: list[str], job_num: int) -> str:
        job_id = f"j{job_num}"
        self.running[job_id] = (overrides, job_num)
        self.submitted.append((overrides, job_num))
        self.max_in_flight = max(self.max_in_flight, len(self.running))
        return job_id

    def poll(self) -> list[tuple[str, Outcome]]:
        if not self.running:
            return []
        self.polls += 1
        if self.crash_after_polls is not None and self.polls > self.crash_after_polls:
            raise KeyboardInterrupt("simulated driver crash")
        ids = sorted(self.running, key=lambda j: int(j[1:]))
        if self.order_by_content:
            ids.sort(key=lambda j: hash_text(" ".join(self.running[j][0])))
        elif self.order_seed is not None:
            self.rng.shuffle(ids)
        out = []
        for job_id in ids[: self.max_per_poll]:
            overrides, job_num = self.running.pop(job_id)
            out.append((job_id, self.fn(parse(overrides), job_num)))
        return out

    def cancel(self, job_id: str) -> None:
        self.running.pop(job_id, None)
        self.cancelled.append(job_id)

    def attach(self, job_id: str) -> bool:
        return False

    def run_batch(self, batch):
        raise NotImplementedError


def make_settings(**changes) -> Settings:
    """Loop settings for tests and benchmarks; keyword arguments override the defaults."""
    base = dict(
        direction="minimize",
        seeds=(1, 2),
        seed_key="seed",
        seed_mode="per_seed",
        fidelity_key="budget",
        n_workers=3,
        max_trials=None,
        max_env_steps=None,
        max_wall_s=None,
        on_exhaustion="drain",
        max_retries=1,
        failed_value="worst",
        max_failure_rate=0.5,
        min_trials_for_abort=4,
        failed_fitness=math.inf,
        poll_interval_s=0.0,
        sweep_seed=0,
        random_weights={},
        max_batch_size=None,
    )
    base.update(changes)
    return Settings(**base)
