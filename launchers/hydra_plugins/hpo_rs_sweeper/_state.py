"""The state of a sweep as a function of its journal: `SweepState.apply(event)`.

Live, the loop appends an event and then applies it; a resume applies each logged event to a
fresh state with a fresh optimizer (same seed, same ask/tell order, hence the same state).
Nothing else changes the state, so a resumed sweep is the sweep that was interrupted.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, assert_never

from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._events import (
    Ask,
    Cancel,
    Event,
    Header,
    Intent,
    Reserve,
    Result,
    Seed,
    Stop,
    Submit,
    Tell,
)
from hydra_plugins.hpo_rs_sweeper._optimizers import Optimizer
from hydra_plugins.hpo_rs_sweeper._records import IncumbentRecord, TrialRecord
from hydra_plugins.hpo_rs_sweeper._trials import Best, Trial
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf

log = logging.getLogger(__name__)

RULES = ("full_budget", "any_fidelity")


class ResumeMismatch(ValueError):
    """A resume with settings that differ from the journal's sweep; the message names one."""


@dataclass
class SeedRun:
    """One (trial, seed) unit of work: a job per attempt."""

    seed: Seed
    attempt: int = 0
    job_id: str | None = None
    job_num: int | None = None
    pack: str | None = None  # the packed job its attempt runs in, if packed
    outcome: Outcome | None = None
    started: float | None = None
    finished: float | None = None
    errors: list[str] = field(default_factory=list)

    @property
    def n_seeds(self) -> int:
        """Seeds this run trains (all of them in one job with seeds.mode=all)."""
        return len(self.seed) if isinstance(self.seed, tuple) else 1

    @property
    def running_job(self) -> str | None:
        """The job id while the run is in flight (submitted, not finished), else None."""
        return self.job_id if self.outcome is None else None

    @property
    def worker(self) -> str | None:
        """What occupies a worker while the run is in flight: its packed job, or its own."""
        return (self.pack or self.job_id) if self.outcome is None else None


@dataclass
class TrialState:
    """A trial between ask and tell."""

    trial: Trial
    overrides: list[str]
    runs: list[SeedRun]
    asked_at: float

    @property
    def done(self) -> bool:
        """Every run has its final outcome."""
        return all(r.outcome is not None for r in self.runs)


class SweepState:
    """Pending trials, records, counters: everything a journal determines."""

    def __init__(
        self,
        optimizer: Optimizer,
        sweep_dir: Path,
        conf: SweeperConf,
        header: dict[str, Any] | None = None,
    ) -> None:
        self.opt = optimizer
        self.sweep_dir = sweep_dir
        self.direction, self.sign, self.incumbent_rule = conf.direction, conf.sign, conf.incumbent
        self.failed_value = conf.failure.failed_value
        # everything that decides the trials, as JSON would give it back
        self.header = json.loads(json.dumps(header))  # None stays None
        self.logged_header: dict[str, Any] | None = None  # the journal's last header
        self.pending: dict[int, TrialState] = {}
        self.job_to_run: dict[str, tuple[int, int]] = {}
        self.trials: list[TrialRecord] = []
        self.incumbents: list[IncumbentRecord] = []
        self.next_job_num = 0
        self.reserved_steps = 0
        self.worst_raw: float | None = None  # of the ok values, in the task's direction
        self.seconds_per_step = 0.0  # the slowest seen: what a new job is expected to take
        self.elapsed_before = 0.0  # driver time of the sessions that ended with a stop
        self.session_start: float | None = None

    def apply(self, event: Event) -> bool:
        """Apply one event; True when it changed the incumbent (a tell can)."""
        if event.time and self.session_start is None:
            self.session_start = event.time
        match event:
            case Header():
                self._check_header(event.sweep)
            case Ask():
                self._ask(event)
            case Intent():
                self.next_job_num = max(self.next_job_num, event.job_num + 1)
            case Submit():
                self._submit(event)
            case Result():
                self._result(event)
            case Reserve():
                self._reserve(event)
            case Tell():
                return self._tell(event)
            case Cancel():
                for run in self.pending.pop(event.trial_id).runs:
                    self._forget_job(run)
            case Stop():
                self.elapsed_before, self.session_start = event.elapsed_s, None
            case _:  # pragma: no mutate - the type checker's exhaustiveness check, no behaviour
                assert_never(event)  # pragma: no mutate
        return False

    def elapsed(self, now: float) -> float:
        """Driver wall time of the sweep so far, over all its sessions."""
        start = self.session_start if self.session_start is not None else now
        return self.elapsed_before + now - start

    def _check_header(self, logged: dict[str, Any]) -> None:
        """Refuse to continue a different sweep, naming the first setting that differs.

        Where both headers hold the composed task config, it decides what the fixed overrides
        mean (their order, one equal to a default), and `changed_task_config` compares it
        after the replay, against the journal's last header.
        """
        self.logged_header = logged
        if self.header is None:
            return
        by_config = "task_config" in logged and "task_config" in self.header
        for key in sorted((set(logged) | set(self.header)) - {"task_config"}):
            was, now = logged.get(key), self.header.get(key)
            if key == "fixed_overrides" and (by_config or sorted(was or ()) == sorted(now or ())):
                continue
            if was != now:
                raise ResumeMismatch(
                    f"resume refused: `{key}` was {was!r} in the journal of {self.sweep_dir}, "
                    f"now {now!r}. A resume continues the same sweep (only limits may change); "
                    "start a new hydra.sweep.dir for different settings"
                )

    def changed_task_config(self) -> str | None:
        """How the task's composed config differs from the journal's last one (None: same).

        A config file edited between a crash and its resume (`maximize: true` in the task's
        own file, a preset) changes no command line, yet makes one sweep optimise two tasks.
        """
        was = (self.logged_header or {}).get("task_config")
        now = (self.header or {}).get("task_config")
        if was is None or now is None:
            return None
        differences = _differences(was, now)
        if not differences:
            return None
        key, old, new = differences[0]
        more = f" (and {len(differences) - 1} more)" if len(differences) > 1 else ""
        return f"`{key}` was {old!r} when the sweep started, now {new!r}{more}"

    @property
    def header_due(self) -> bool:
        """The current header is to be journaled: none yet, or its task config is new."""
        if self.header is None:
            return False
        logged = self.logged_header
        return logged is None or logged.get("task_config") != self.header.get("task_config")

    def _ask(self, event: Ask) -> None:
        # live, the loop asked just before; on replay the optimizer asks now, and must agree
        trial = self.opt.trials.get(event.trial.trial_id) or self.opt.ask()
        if trial != event.trial:
            raise ResumeMismatch(
                f"resume mismatch at trial {event.trial.trial_id}: the optimizer asks "
                f"{trial} where the journal has {event.trial}; the sweep configuration or code "
                "changed since the journal was written"
            )
        runs = [SeedRun(seed) for seed in event.seeds]
        self.pending[trial.trial_id] = TrialState(trial, list(event.overrides), runs, event.time)
        self.reserved_steps += event.reserved_steps

    def _submit(self, event: Submit) -> None:
        run = self.pending[event.trial_id].runs[event.run]
        run.job_id, run.job_num, run.attempt = event.job_id, event.job_num, event.attempt
        run.pack = event.pack
        run.started = event.time
        self.job_to_run[event.job_id] = (event.trial_id, event.run)
        self.next_job_num = max(self.next_job_num, event.job_num + 1)

    def _forget_job(self, run: SeedRun) -> None:
        """The run's job no longer maps to it (finished, retried or cancelled)."""
        if run.job_id is not None:
            self.job_to_run.pop(run.job_id, None)

    def _reserve(self, event: Reserve) -> None:
        self.reserved_steps += event.steps
        if event.run is not None:  # the retry: the run waits to be submitted again
            run = self.pending[event.trial_id].runs[event.run]
            run.errors.append(event.error or "unknown error")
            run.attempt += 1
            self._forget_job(run)
            run.job_id = run.pack = None

    def _result(self, event: Result) -> None:
        run = self.pending[event.trial_id].runs[event.run]
        run.outcome, run.finished, run.errors = event.outcome, event.time, list(event.errors)
        self._forget_job(run)
        budget = self.pending[event.trial_id].trial.budget
        self.reserved_steps += _cost(budget, run) - budget * run.n_seeds  # trained, not asked
        if event.outcome.ok and run.started is not None:  # budgets are whole quanta: >= 1
            per_step = (event.time - run.started) / budget
            self.seconds_per_step = max(self.seconds_per_step, per_step)

    def best(self, rule: str | None = None) -> Best | None:
        """The incumbent under `rule` (default: the sweep's `hydra.sweeper.incumbent`)."""
        return self.opt.incumbent(any_fidelity=(rule or self.incumbent_rule) == "any_fidelity")

    def bests(self) -> dict[str, Best | None]:
        """The incumbent under each rule."""
        return {rule: self.best(rule) for rule in RULES}

    def _tell(self, event: Tell) -> bool:
        event = self._finite(event)
        state = self.pending.pop(event.trial_id)
        for run in state.runs:
            self._forget_job(run)
        self.opt.tell(state.trial.trial_id, event.fitness)
        if event.status == "ok" and event.value is not None:
            raw = event.value
            worse = max if self.direction == "minimize" else min
            self.worst_raw = raw if self.worst_raw is None else worse(self.worst_raw, raw)
        trial = state.trial
        self.trials.append(
            TrialRecord(
                trial_id=trial.trial_id,
                config=trial.config,
                bracket=trial.bracket,
                rung=trial.rung,
                budget=trial.budget,
                origin=trial.origin,
                seeds=[_record_seed(r.seed) for r in state.runs],
                seed_values=list(event.seed_values),
                value=event.value,
                fitness=event.fitness,
                direction=self.direction,
                cost=sum(_cost(trial.budget, r) for r in state.runs),
                status=event.status,
                errors=list(event.errors),
                retries=sum(r.attempt for r in state.runs),
                job_ids=[r.job_id for r in state.runs],
                job_nums=[r.job_num for r in state.runs],
                job_dirs=[
                    # every run of a told trial has its outcome: the test is for the type checker
                    self._relative(r.outcome.job_dir if r.outcome else None)  # pragma: no mutate
                    for r in state.runs
                ],
                asked_at=state.asked_at,
                told_at=event.time,
                overrides=state.overrides,
            )
        )
        best = self.best()
        if best is None or (
            self.incumbents and self.incumbents[-1].trial_id == best.trial.trial_id
        ):
            return False
        self.incumbents.append(
            IncumbentRecord(
                trial_id=best.trial.trial_id,
                config=best.trial.config,
                value=self.sign * best.fitness,
                fitness=best.fitness,
                budget=best.trial.budget,
                cumulative_cost=sum(r.cost for r in self.trials),
                wall_s=self.elapsed(event.time),
                n_trials=len(self.trials),
            )
        )
        return True

    def _finite(self, event: Tell) -> Tell:
        """A tell of an older journal with a NaN or infinite value, as this version tells it.

        A NaN failed_value, or a mean that overflowed, was once journaled as it was; every
        resume then died at that line. Replayed as a failed trial told the failure value.
        """
        if not math.isnan(event.fitness) and (event.value is None or math.isfinite(event.value)):
            return event
        given = self.failed_value
        raw = self.worst_raw if given == "worst" else float(given)
        fitness = self.sign * raw if raw is not None else math.inf
        log.warning(
            "the journal tells trial %d the non-finite value %s (journaled by an older version); "
            "replayed as a failed trial with the value %s (hydra.sweeper.failure.failed_value)",
            event.trial_id,
            event.value if event.status == "ok" else event.fitness,
            raw,
        )
        return replace(event, status="failed", value=raw, fitness=fitness)

    def _relative(self, job_dir: str | None) -> str | None:
        """A job dir inside the sweep dir as a path relative to it: a moved sweep keeps it."""
        if job_dir is None:
            return None
        path, root = Path(job_dir).resolve(), self.sweep_dir.resolve()
        return str(path.relative_to(root)) if path.is_relative_to(root) else job_dir


def _differences(was: Any, now: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, old, new) of every leaf that differs between two config trees."""
    if isinstance(was, dict) and isinstance(now, dict):
        found = []
        for key in sorted(set(was) | set(now)):  # JSON's keys: strings
            path = f"{prefix}.{key}" if prefix else key
            found += _differences(was.get(key, "<absent>"), now.get(key, "<absent>"), path)
        return found
    return [] if was == now else [(prefix or "<the whole config>", was, now)]


def _record_seed(seed: Seed) -> int | list[int]:
    """A run's seed in its record: a job's seeds (mode all) as a list, as JSON writes them."""
    return list(seed) if isinstance(seed, tuple) else seed  # pragma: no mutate (same JSON)


def _cost(budget: int, run: SeedRun) -> int:
    """Steps a run cost, once it has its outcome (None: typing): trained, else its budget."""
    steps = run.outcome.env_steps if run.outcome is not None else None  # pragma: no mutate
    return budget * run.n_seeds if steps is None else steps
