"""A discrete-event simulation of a whole campaign before spending it (`--dry-run --simulate`).

The campaign's own `Scheduler` decides what starts when; each sweep is the real sweep loop
(`SweepLoop` over DEHB or random search, its rungs from the sweep's own dry run, its seeds,
its asynchronous workers) on a simulated clock, and every job lasts its budget over
`job_resources.steps_per_s` (conf/config.yaml) times seeded lognormal noise. Nothing trains;
it prints per cell the sweep and evaluation hours and the core- and GPU-hours, then
`makespan <H> h (lower bound <L> h), sequential <S> h`.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import os
import random
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from hydra_plugins.hpo_rs_sweeper.api import (
    Outcome,
    Schedule,
    SweepLoop,
    optimizer_entry,
    to_configspace,
    typed_conf,
)
from omegaconf import OmegaConf

from launchers.campaign_plan import (
    CONF,
    ROOT,
    WORKERS,
    CampaignError,
    Cell,
    Preset,
    expected_hours,
    per_pair,
    task_command,
)
from launchers.campaign_schedule import Scheduler, Task

log = logging.getLogger("campaign")
NOISE_SIGMA = 0.25  # lognormal spread of a job's duration around budget / steps_per_s


class ClockBackend:
    """Jobs on a simulated clock: each lasts its budget over the rate, with seeded noise."""

    jobs_outlive_driver = False

    def __init__(self, rate: float, budget_key: str, rng: random.Random) -> None:
        self.rate, self.budget_key, self.rng = rate, budget_key, rng
        self.now = 0.0
        self.busy_s = 0.0  # job-seconds: what the sweep costs its pool
        self.queue: list[tuple[float, int, str]] = []

    def _duration(self, overrides: list[str]) -> float:
        budget = next(int(o.split("=")[1]) for o in overrides if o.startswith(self.budget_key))
        return budget / self.rate * self.rng.lognormvariate(0.0, NOISE_SIGMA)

    def submit(self, overrides: list[str], job_num: int) -> str:
        """Start a job now; it ends at its simulated duration."""
        duration = self._duration(overrides)
        self.busy_s += duration
        heapq.heappush(self.queue, (self.now + duration, job_num, f"j{job_num}"))
        return f"j{job_num}"

    def submit_pack(self, members: Sequence[tuple[list[str], int]]) -> tuple[str, list[str]]:
        """Start a packed job now: its members end together, as if trained one by one.

        An upper bound: a pack that trains in one program is faster, by a factor that no
        rate in `job_resources` gives yet.
        """
        end = self.now + sum(self._duration(overrides) for overrides, _ in members)
        self.busy_s += end - self.now
        ids = [f"j{job_num}" for _, job_num in members]
        for (_, job_num), job_id in zip(members, ids, strict=True):
            heapq.heappush(self.queue, (end, job_num, job_id))
        return ids[0], ids

    def poll(self) -> list[tuple[str, Outcome]]:
        """The next job to end, the clock moved to its end."""
        if not self.queue:
            return []
        self.now, _, job_id = heapq.heappop(self.queue)
        return [(job_id, Outcome(True, (self.rng.random(),)))]

    def cancel(self, job_id: str) -> None:
        """Nothing to cancel: no limit of a simulated sweep cancels."""

    def attach(self, job_id: str) -> bool:
        """A simulation is never resumed."""
        return False

    def close(self) -> None:
        """Nothing to release: a simulated job is a finishing time."""


@dataclass(frozen=True)
class Plan:
    """What a cell's sweeps do, from the sweep's own dry run."""

    algorithm: str  # a registered optimiser: dehb, random, ...
    budgets: tuple[int, ...]
    eta: int
    n_brackets: int | None
    n_trials: int | None
    seeds: tuple[int, ...]
    fidelity_key: str
    steps_per_s: float  # of one training job (`job_resources`, as the sweep composed it)
    cpus: int  # of one job


def cell_plan(cell: Cell, preset: Preset, folder: Path) -> Plan:
    """Run the sweep's dry run (it writes fidelity_schedule.yaml) and read its plan."""
    sweep_dir = folder / cell.folder
    command = task_command(
        [
            *cell.overrides(preset.budget),
            *preset.overrides,
            *preset.sweep_overrides,
            "hydra.sweeper.dry_run=true",
            f"hydra.sweep.dir={sweep_dir}",
        ],
        multirun=True,
    )
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise CampaignError(f"the dry run of {cell.label} failed: {done.stderr[-2000:]}")
    record = OmegaConf.to_container(OmegaConf.load(sweep_dir / "fidelity_schedule.yaml"))
    assert isinstance(record, dict)
    # the sweeper's inputs as it resolved them: multirun.yaml keeps the config's
    # interpolations (`${hpo_rs.sweep_seeds:}`), which this process cannot resolve; its
    # `job_resources` rates and cores are plain values
    resources = OmegaConf.load(sweep_dir / "multirun.yaml").job_resources
    return Plan(
        str(record["algorithm"]),
        tuple(int(b) for b in record["budgets"]),
        int(record["eta"]),
        record.get("n_brackets"),
        record.get("n_trials"),
        tuple(int(s) for s in record["seeds"]),
        str(record["fidelity_key"]),
        float(per_pair(resources.steps_per_s, cell)),
        int(per_pair(resources.cpus, cell)),
    )


def _hours(hours: float) -> str:
    """Whole hours for a campaign of days; tenths for one of minutes (a smoke preset)."""
    return f"{hours:.0f}" if hours >= 10 else f"{hours:.1f}"


def _plans(preset: Preset, optimised: list[Cell]) -> dict[tuple[str, str, str], Plan]:
    """Every optimised experiment's plan; one dry run per (env, algo, experiment), in parallel."""
    first = {(c.env, c.algo, c.experiment): c for c in optimised}
    with tempfile.TemporaryDirectory() as folder, ThreadPoolExecutor(os.cpu_count()) as pool:
        futures = {k: pool.submit(cell_plan, c, preset, Path(folder)) for k, c in first.items()}
        return {key: future.result() for key, future in futures.items()}


def simulate_sweep(cell: Cell, plan: Plan, seed: int, workers: int) -> tuple[float, float]:
    """One sweep on the simulated clock: (its hours, its job-hours)."""
    lines = [
        "direction=minimize",
        f"seed={seed}",
        f"fidelity.key={plan.fidelity_key}",
        f"fidelity.max={plan.budgets[-1]}",
        f"seeds.values=[{','.join(map(str, plan.seeds))}]",
        f"n_workers={workers}",
        "poll_interval_s=0",
        f"limits.brackets={plan.n_brackets if plan.n_brackets is not None else 'null'}",
        f"limits.n_trials={plan.n_trials if plan.n_trials is not None else 'null'}",
    ]
    conf = typed_conf(plan.algorithm, OmegaConf.from_dotlist(lines))
    schedule = Schedule(plan.budgets, plan.eta)
    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=seed)  # timing ignores the space
    optimizer = optimizer_entry(plan.algorithm).make(space, schedule, conf, plan.n_trials)
    noise = random.Random(f"{cell}|{seed}")
    backend = ClockBackend(plan.steps_per_s, f"{plan.fidelity_key}=", noise)
    with tempfile.TemporaryDirectory(dir="/dev/shm" if Path("/dev/shm").is_dir() else None) as tmp:
        loop = SweepLoop(optimizer, backend, conf, Path(tmp), lambda o: None, capacity=workers)
        loop.run()
    return backend.now / 3600, backend.busy_s / 3600


@dataclass
class _Totals:
    """What the schedule is measured against."""

    capacity: dict[str, float]  # pool -> job slots
    durations: dict[str, float]  # task name -> hours
    busy: dict[str, float]  # pool -> slot-hours held (a task bigger than its pool: the pool)
    longest: float = 0.0  # the longest sweep plus its evaluations
    sequential: float = 0.0  # every sweep and evaluation one after another

    def task(
        self,
        name: str,
        kind: str,
        pool: str,
        slots: int,
        hours: float,
        priority: float = float("inf"),
        follow: tuple[Task, ...] = (),
    ) -> Task:
        """A task of the real scheduler, its simulated hours and slot-hours counted."""
        self.durations[name] = hours
        self.busy[pool] += min(slots, self.capacity[pool]) * hours
        self.sequential += hours
        return Task(name, kind, pool, slots, priority, lambda: list(follow))


def simulate(
    preset: Preset, selected: list[Cell], capacity: dict[str, float]
) -> tuple[str, dict[str, float]]:
    """The campaign's schedule on a simulated cluster: the report and its three figures."""
    logging.getLogger("hydra_plugins").setLevel(logging.WARNING)  # no per-trial lines
    workers = next(
        (int(o.removeprefix(WORKERS)) for o in preset.sweep_overrides if o.startswith(WORKERS)),
        preset.sweep_workers,
    )
    n_eval = len(preset.evaluation_seeds)
    plans = _plans(preset, [c for c in selected if c.experiment != "base/base"])
    totals = _Totals(capacity, {}, {pool: 0.0 for pool in capacity})
    tasks: list[Task] = []
    rows: list[str] = []
    for cell in selected:
        trainer = OmegaConf.load(CONF / "env" / f"{cell.env}.yaml").trainer
        pool = "gpu" if trainer == "brax" and "gpu" in capacity else "cpu"
        pair = _pair_plan(cell, plans)  # a baseline cell has no sweep: its pair's composition
        full = pair.budgets[-1]
        rng = random.Random(f"{cell}|evaluations")
        runs = [None] if cell.experiment == "base/base" else list(preset.optimisation_seeds)
        sweep_hours, job_hours, eval_hours = [], 0.0, 0.0
        for seed in runs:
            evals = [
                full / pair.steps_per_s / 3600 * rng.lognormvariate(0.0, NOISE_SIGMA)
                for _ in range(n_eval)
            ]
            job_hours += sum(evals)
            eval_hours = max(eval_hours, max(evals))
            follow = totals.task(
                f"evaluations {cell.label} {seed}", "training", pool, n_eval, max(evals)
            )
            if seed is None:
                tasks.append(follow)
                totals.longest = max(totals.longest, max(evals))
                continue
            hours, busy = simulate_sweep(
                cell, plans[(cell.env, cell.algo, cell.experiment)], seed, workers
            )
            sweep_hours.append(hours)
            job_hours += busy
            name = f"sweep {cell.label} run {seed}"
            tasks.append(
                totals.task(
                    name, "sweep", pool, workers, hours, expected_hours(cell, preset), (follow,)
                )
            )
            totals.longest = max(totals.longest, hours + max(evals))
        unit = "GPU" if pool == "gpu" else "core"
        cost = job_hours * (1 if pool == "gpu" else pair.cpus)
        sweep = f"sweep {statistics.median(sweep_hours):7.1f} h" if sweep_hours else " " * 15
        rows.append(
            f"  {cell.label:40s} {sweep}  evaluations {eval_hours:6.1f} h  "
            f"{cost:10,.0f} {unit}-hours"
        )
    makespan = _run(tasks, capacity, preset.max_sweeps, totals.durations)
    bound = max(totals.longest, *(totals.busy[p] / capacity[p] for p in capacity))
    rows.append(
        f"makespan {_hours(makespan)} h (lower bound {_hours(bound)} h), "
        f"sequential {_hours(totals.sequential)} h"
    )
    return "\n".join(rows), {"makespan": makespan, "bound": bound, "sequential": totals.sequential}


def _pair_plan(cell: Cell, plans: dict[tuple[str, str, str], Plan]) -> Plan:
    """A plan of the cell's (env, algo): the full budget, job rate and cores of its trainings."""
    plan = next((p for (e, a, _), p in plans.items() if (e, a) == (cell.env, cell.algo)), None)
    if plan is None:
        raise CampaignError(f"{cell.label}: simulate it with an optimised experiment of its pair")
    return plan


def _run(
    tasks: list[Task], capacity: dict[str, float], max_sweeps: int, durations: dict[str, float]
) -> float:
    """Discrete-event run of the Scheduler: the hours until the last task ends."""
    scheduler = Scheduler(tasks, capacity, max_sweeps)
    now = 0.0
    ends: list[tuple[float, int, Task]] = []
    order = itertools.count()
    while not scheduler.done:
        for task in scheduler.start():
            heapq.heappush(ends, (now + durations[task.name], next(order), task))
        now, _, task = heapq.heappop(ends)
        scheduler.finish(task, task.run())
    return now


def parse_pools(text: str) -> dict[str, float]:
    """`cpu=256,gpu=32` -> {"cpu": 256.0, "gpu": 32.0}."""
    pools: dict[str, float] = {}
    for part in text.split(","):
        name, _, value = part.partition("=")
        if name not in ("cpu", "gpu") or not value.isdigit() or int(value) < 1:
            raise CampaignError(f"--simulate {text!r}: give pools as cpu=<jobs>,gpu=<jobs>")
        pools[name] = float(value)
    if "cpu" not in pools:
        raise CampaignError(f"--simulate {text!r}: the cpu pool is required")
    return pools


if __name__ == "__main__":
    sys.exit("run it through the campaign: python -m launchers.campaign --dry-run --simulate ...")
