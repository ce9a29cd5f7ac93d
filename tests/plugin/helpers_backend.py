"""An in-process backend for sweep-loop tests (imported by them, not a test module).

It runs a Python function per job with a scripted completion order, which real submitit
cannot offer; the real backends are exercised by the subprocess tests in test_sweeps.py.
"""

from __future__ import annotations

import hashlib
import random
from collections.abc import Callable

from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf, typed_conf
from omegaconf import OmegaConf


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
        self.packs: list[list[int]] = []

    def submit(self, overrides: list[str], job_num: int) -> str:
        job_id = f"j{job_num}"
        self.running[job_id] = (overrides, job_num)
        self.submitted.append((overrides, job_num))
        self.max_in_flight = max(self.max_in_flight, len(self.running))
        return job_id

    def submit_pack(self, members: list[tuple[list[str], int]]) -> tuple[str, list[str]]:
        """Each member as a job of its own (they finish in this backend's order); the pack
        is kept in `packs`: its job numbers."""
        ids = [self.submit(overrides, job_num) for overrides, job_num in members]
        self.packs.append([job_num for _, job_num in members])
        return f"p{members[0][1]}", ids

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

    def close(self) -> None:
        self.closed = True


class StepClock:
    """A clock for the loop's `clock`: 1000 s at the start, one second more at each reading."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


# flat test names -> the sweeper config's keys
_KEYS = {
    "direction": "direction",
    "seeds": "seeds.values",
    "seed_key": "seeds.key",
    "seed_mode": "seeds.mode",
    "fidelity_key": "fidelity.key",
    "n_workers": "n_workers",
    "brackets": "limits.brackets",
    "max_trials": "limits.n_trials",
    "max_env_steps": "limits.env_steps",
    "max_wall_s": "limits.wall_time_s",
    "on_exhaustion": "limits.on_exhaustion",
    "max_retries": "failure.max_retries",
    "failed_value": "failure.failed_value",
    "max_failure_rate": "failure.max_failure_rate",
    "min_trials_for_abort": "failure.min_trials",
    "failed_fitness": "failed_fitness",
    "poll_interval_s": "poll_interval_s",
    "sweep_seed": "seed",
    "random_weights": "random_weights",
    "max_batch_size": "max_batch_size",
    "incumbent": "incumbent",
    "accept_changed_config": "accept_changed_config",
    "pack_size": "pack.size",
    "pack_function": "pack.function",
    "pack_static": "pack.static",
}


def make_conf(**changes) -> SweeperConf:
    """The typed DEHB sweeper config for tests and benchmarks; keyword arguments override."""
    base = dict(
        seeds=[1, 2],
        fidelity_key="budget",
        n_workers=3,
        max_failure_rate=0.5,
        poll_interval_s=0.0,
        brackets=None,
    )
    base.update(changes)
    if all(base.get(k) is None for k in ("brackets", "max_trials", "max_env_steps", "max_wall_s")):
        base["brackets"] = 1_000  # the tests' optimizers carry their own bracket limit
    conf = OmegaConf.create({"fidelity": {"max": 90}})
    for key, value in base.items():
        OmegaConf.update(conf, _KEYS[key], list(value) if isinstance(value, tuple) else value)
    return typed_conf("dehb", conf)


def unit_interval_loop(
    tmp_path,
    backend,
    *,
    max_brackets=1,
    max_trials=None,
    clock=None,
    lock=None,
    capacity=None,
    **conf,
) -> SweepLoop:
    """A loop over x in [0, 1], DEHB with budgets 1/3/9, on the StepClock unless given one."""
    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=max_brackets)
    return SweepLoop(
        opt,
        backend,
        make_conf(**conf),
        tmp_path,
        lambda o: None,
        header={"algorithm": "dehb"},
        max_trials=max_trials,
        capacity=capacity,
        lock=lock,
        clock=clock or StepClock(),
    )
