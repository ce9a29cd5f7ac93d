"""The sweep loop: scheduling, limits and the failure policy, over a journal and a backend.

Knows configurations, budgets, seeds, values and jobs; nothing about RL. Every change is an
event appended to `sweeper_events.jsonl` before it is applied to the state (live = append,
then apply; resume = apply each logged one), so a crash at any point loses nothing that
finished. The derived outputs follow every tell.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from hydra_plugins.hpo_rs_sweeper._backends import Backend, Outcome
from hydra_plugins.hpo_rs_sweeper._events import (
    EVENTS,
    Ask,
    Cancel,
    Event,
    Header,
    Intent,
    Journal,
    JournalError,
    Reserve,
    Result,
    Stop,
    Submit,
    Tell,
)
from hydra_plugins.hpo_rs_sweeper._files import HeldLock, naming_a_full_disk
from hydra_plugins.hpo_rs_sweeper._optimizers import Optimizer
from hydra_plugins.hpo_rs_sweeper._plan import seed_override, trial_overrides, trial_seeds
from hydra_plugins.hpo_rs_sweeper._policy import fold_seeds, should_retry, too_many_failures
from hydra_plugins.hpo_rs_sweeper._records import Outputs, progress_line, waiting_line
from hydra_plugins.hpo_rs_sweeper._state import ResumeMismatch, SweepState, TrialState
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf

log = logging.getLogger(__name__)


STILL_WAITING_S = 300.0  # how often a driver waiting for results says so


class DriverStopped(RuntimeError):
    """SIGINT or SIGTERM stopped the driver; the journal holds everything to resume."""


class StopNow(KeyboardInterrupt):
    """A second stop signal: out at once, from wherever the driver is.

    No Exception, so that no `except Exception` on the way (Hydra's in-process job runner)
    takes it for a failed job.
    """


class SweepAborted(RuntimeError):
    """The failure policy ended the sweep (too many failed trials); the message names them."""


class SweepLoop:
    """One sweep: the optimizer, a backend, the journal and the limits and failure policy."""

    def __init__(
        self,
        optimizer: Optimizer,
        backend: Backend,
        conf: SweeperConf,
        sweep_dir: Path,
        write_final_config: Callable[[list[str]], None],
        fixed_overrides: Sequence[str] = (),
        header: dict[str, object] | None = None,
        max_trials: int | None = None,
        total_env_steps: int | None = None,
        capacity: int | None = None,
        lock: HeldLock | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.opt, self.backend, self.conf = optimizer, backend, conf
        self.clock = clock  # every event's time and every limit's reading (a test's own)
        self.fixed_overrides = list(fixed_overrides)
        self.max_trials = max_trials if max_trials is not None else conf.limits.n_trials
        self.total_env_steps = total_env_steps or conf.limits.env_steps
        self.capacity = capacity or conf.workers
        self.state = SweepState(optimizer, sweep_dir, conf, header)
        self.journal = Journal(sweep_dir / EVENTS, guard=lock.verify if lock else None)
        self.outputs = Outputs(
            sweep_dir, optimizer.name, conf.incumbent, conf.sign, write_final_config
        )
        self.exhausted = False  # pragma: no mutate (read for its truth: None reads as False)
        self.stop_requested: str | None = None  # set by `request_stop`: stop cleanly
        self._wake = threading.Event()  # ends the wait between polls at once on a stop
        self._quiet_since = self.clock()  # the last progress line (a hung job prints none)
        self._last_result = self._quiet_since

    def request_stop(self, reason: str) -> None:
        """Stop after the current step (a signal handler's call): journaled, resumable."""
        self.stop_requested = reason
        self._wake.set()

    def _log(self, event: Event) -> bool:
        """Live: append the event, then apply it (True when the incumbent changed)."""
        self.journal.append(event)
        return self.state.apply(event)

    def replay(self, events: list[Event] | None = None) -> None:
        """Rebuild the state from the journal (resume), truncating a torn tail first.

        `events`: the journal as the caller already read (and repaired) it.
        """
        logged = self.journal.read(repair=True) if events is None else events
        for number, event in enumerate(logged, start=1):
            try:
                self.state.apply(event)
            except KeyError as err:  # an event of a trial or run no earlier line introduced
                raise JournalError(
                    f"{self.journal.path} line {number}: a {event.kind} event for trial/run "
                    f"{err} that no earlier line asked for; two drivers wrote this journal at "
                    "once, or it was edited: restore it from a copy, or start a new sweep dir"
                ) from None
        change = self.state.changed_task_config()
        if change is not None and not self.conf.accept_changed_config:
            raise ResumeMismatch(
                f"resume refused: the task's config changed since the sweep in "
                f"{self.state.sweep_dir} started: {change}; its trials would optimise two "
                "tasks. Undo the change, start a new hydra.sweep.dir, or pass "
                "hydra.sweeper.accept_changed_config=true to continue with it knowingly"
            )
        if change is not None:
            log.warning("continuing with a changed task config (accepted): %s", change)
        self._rewrite()  # the line files now match the log exactly
        log.info(
            "resumed %s: %d trials finished, %d pending, next job #%d",
            self.state.sweep_dir,
            len(self.state.trials),
            len(self.state.pending),
            self.state.next_job_num,
        )

    def run(self) -> None:
        """Run until the optimizer is finished or a limit is reached; never hangs on failures.

        Raises:
            DriverStopped: after `stop_requested` was set (SIGINT, SIGTERM): journaled, local
                jobs cancelled, so `resume=true` continues without a job running twice.
        """
        header = self.state.header
        if header is not None and self.state.header_due:  # none yet, or a changed task config
            self._log(Header(header, self.clock()))
        if not self.state.trials:
            self._rewrite()  # a fresh sweep: empty line files to append to
        with naming_a_full_disk(self.state.sweep_dir, "its files or a job's"):
            self._resume_pending()
            self._loop()
        self._log_stop(None)
        self._rewrite()

    def _log_stop(self, reason: str | None) -> None:
        """Journal that this driver stops: at the end (None), on a signal, on an abort."""
        self._log(Stop(self.state.elapsed(self.clock()), self.clock(), reason))

    def _loop(self) -> None:
        while True:
            if self.stop_requested is not None:
                self._stop()
            self._fill()
            self._check_failure_rate()
            if any(r.outcome is None for st in self.state.pending.values() for r in st.runs):
                self._collect()
                self._check_failure_rate()
                if self._wall_exceeded() and self.conf.limits.on_exhaustion == "cancel":
                    self._cancel_all()
                    return
                continue
            if self.exhausted or self.opt.next_budget() is None:
                return

    def _stop(self) -> NoReturn:
        """Stop on request: cancel the jobs that would die with us, journal, say so, raise."""
        kept = self.backend.jobs_outlive_driver
        jobs = (r.running_job for st in self.state.pending.values() for r in st.runs)
        in_flight = [job for job in jobs if job is not None]
        for job in [] if kept else in_flight:
            self.backend.cancel(job)
        self._log_stop(self.stop_requested)
        self._rewrite()
        raise DriverStopped(
            f"stopped by {self.stop_requested} with {len(self.state.trials)} trials finished: "
            + (
                "jobs in flight left running, to be re-attached"
                if kept
                else f"{len(in_flight)} job(s) in flight cancelled, to be run again"
            )
            + " on resume (hydra.sweeper.resume=true)"
        )

    def _n_in_flight(self) -> int:
        """Workers busy: jobs in flight, a packed job once however many runs it holds."""
        runs = (r for st in self.state.pending.values() for r in st.runs)
        return len({worker for r in runs if (worker := r.worker) is not None})

    def _wall_exceeded(self) -> bool:
        limit = self.conf.limits.wall_time_s
        return limit is not None and self.state.elapsed(self.clock()) >= limit

    def _can_start(self, budget: int) -> bool:
        limits = self.conf.limits
        if self.max_trials is not None and len(self.opt.trials) >= self.max_trials:
            return False
        cost = budget * len(self.conf.seeds.values)
        if limits.env_steps is not None and self.state.reserved_steps + cost > limits.env_steps:
            return False
        expected = self.state.seconds_per_step * budget
        return limits.wall_time_s is None or (
            self.state.elapsed(self.clock()) + expected <= limits.wall_time_s
        )

    def _fill(self) -> None:
        """Start work up to the worker limit: unsubmitted runs first, then new trials.

        Packed (`pack.size` > 1): trials of the next pack's budget are asked until it holds
        `size` trials, then its waiting runs go out as one job.
        """
        size = self.conf.pack.size
        while self._n_in_flight() < self.capacity:
            waiting = self._next_pack() if size > 1 else self._waiting()[:1]
            while (
                size > 1
                and len({st.trial.trial_id for st, _ in waiting}) < size
                and self._ask(waiting[0][0].trial.budget if waiting else None)
            ):
                waiting = self._next_pack()
            if not waiting:
                if not self._ask(None):
                    return
            elif size > 1:
                self._submit_pack(waiting)
            else:
                self._submit(*waiting[0])

    def _waiting(self) -> list[tuple[TrialState, int]]:
        """Runs to submit (new, or to retry), in trial order."""
        return [
            (st, i)
            for _, st in sorted(self.state.pending.items())
            for i, r in enumerate(st.runs)
            if r.outcome is None and r.job_id is None
        ]

    def _next_pack(self) -> list[tuple[TrialState, int]]:
        """The waiting runs of the next packed job, up to `pack.size` trials.

        Those of the first waiting trial's budget and `pack.static` values.
        """
        waiting = self._waiting()
        if not waiting:
            return []
        static = self.conf.pack.static

        def group(state: TrialState) -> tuple[object, ...]:
            trial = state.trial
            return (trial.budget, *(repr(trial.config.get(key)) for key in static))

        first = group(waiting[0][0])
        members = [(st, i) for st, i in waiting if group(st) == first]
        trials = sorted({st.trial.trial_id for st, _ in members})[: self.conf.pack.size]
        return [(st, i) for st, i in members if st.trial.trial_id in trials]

    def _ask(self, budget: int | None) -> bool:
        """Ask a new trial (of `budget`, when given); False when none is asked.

        None is asked when the optimizer is finished, waits for results in flight, would give
        another budget, or a limit is reached (then no trial is asked again this session).
        """
        next_budget = None if self.exhausted else self.opt.next_budget()
        if next_budget is None or (budget is not None and next_budget != budget):
            return False
        if not self._can_start(next_budget):
            self.exhausted = True
            cancel = self.conf.limits.on_exhaustion == "cancel"
            log.info("limit reached: no new trials; %s", "cancelling" if cancel else "draining")
            if cancel:
                self._cancel_all()
            return False
        trial = self.opt.ask()
        assert trial is not None  # next_budget said one is ready
        seeds = trial_seeds(self.conf)
        reserved = trial.budget * len(self.conf.seeds.values)
        overrides = tuple(trial_overrides(trial, self.conf))
        self._log(Ask(trial, overrides, tuple(seeds), reserved, self.clock()))
        return True

    def _intent(self, state: TrialState, index: int) -> tuple[list[str], int]:
        """A run's command line and the job number spent for it, journaled before its job.

        The number is spent before the job exists: a crash between launch and the submit
        event can never give one job number (and its dir) to two jobs.
        """
        run = state.runs[index]
        job_num = self.state.next_job_num
        overrides = [*self.fixed_overrides, *state.overrides, seed_override(self.conf, run.seed)]
        self._log(Intent(job_num, tuple(overrides), self.clock()))
        return overrides, job_num

    def _submit(self, state: TrialState, index: int) -> None:
        overrides, job_num = self._intent(state, index)
        job_id = self.backend.submit(overrides, job_num)
        attempt = state.runs[index].attempt
        self._log(Submit(state.trial.trial_id, index, job_id, job_num, attempt, self.clock()))

    def _submit_pack(self, members: Sequence[tuple[TrialState, int]]) -> None:
        """Runs as one packed job, each with its own job number (its folder) and Submit."""
        launches = [self._intent(state, index) for state, index in members]
        pack, member_ids = self.backend.submit_pack(launches)
        for (state, index), (_, job_num), job_id in zip(members, launches, member_ids, strict=True):
            attempt, now = state.runs[index].attempt, self.clock()
            self._log(Submit(state.trial.trial_id, index, job_id, job_num, attempt, now, pack))

    def _collect(self) -> None:
        finished = self.backend.poll()
        if not finished:
            self._say_still_waiting()
            self._wake.wait(self.conf.poll_interval_s)  # a stop request ends it at once
        for job_id, outcome in finished:
            self._quiet_since = self._last_result = self.clock()
            if job_id in self.state.job_to_run:
                self._record(*self.state.job_to_run[job_id], outcome)

    def _say_still_waiting(self) -> None:
        """A line every STILL_WAITING_S without a result: the jobs in flight, the oldest's age.

        The last progress line (its ETA) would otherwise stand while a job hangs until its
        timeout.
        """
        now = self.clock()
        if now - self._quiet_since < STILL_WAITING_S:
            return
        self._quiet_since = now
        line = waiting_line(self.state.pending.values(), now, self._last_result)
        if line is not None:
            log.info("[sweep] %s", line)

    def _record(self, trial_id: int, index: int, outcome: Outcome) -> None:
        """A job's outcome: a retry (the policy allows one) or the run's final result."""
        state = self.state.pending[trial_id]
        run = state.runs[index]
        error = outcome.error or "unknown error"
        if should_retry(outcome, run.attempt, self.conf):
            attempt = f"trial {trial_id} seed {run.seed} attempt {run.attempt + 1}"
            log.warning("%s failed: %s; retrying", attempt, error)
            steps = state.trial.budget * run.n_seeds  # a retry spends its budget again
            self._log(Reserve(trial_id, steps, self.clock(), index, error))
            return
        errors = (*run.errors, *(() if outcome.ok else (error,)))
        self._log(Result(trial_id, index, outcome, errors, self.clock()))
        if state.done:
            self._tell(state)

    def _tell(self, state: TrialState) -> None:
        raw, fitness, status, values, errors = fold_seeds(
            state.runs, self.conf, self.state.worst_raw
        )
        event = Tell(state.trial.trial_id, status, raw, fitness, values, errors, self.clock())
        changed = self._log(event)
        trials, bests = self.state.trials, self.state.bests()
        self.outputs.append(
            trials[-1], self.state.incumbents[-1] if changed else None, bests, trials
        )
        elapsed = self.state.elapsed(self.clock())
        line = progress_line(
            trials, bests, self.conf.sign, self._n_in_flight(), self.total_env_steps, elapsed
        )
        log.info("[sweep] %s", line)

    def _resume_pending(self) -> None:
        """Re-attach the jobs a killed driver left in flight, or resubmit them in their order.

        Runs that were never submitted wait for `_fill`, as they did before the crash.
        """
        in_flight = [  # (the pragmas: a job in flight has its number, unique: `or 0` types it)
            (r.job_num or 0, job_id, st, i)  # pragma: no mutate
            for st in self.state.pending.values()
            for i, r in enumerate(st.runs)
            if (job_id := r.running_job) is not None
        ]
        ordered = sorted(in_flight, key=lambda item: item[0])  # pragma: no mutate
        rerun: dict[str, list[tuple[TrialState, int]]] = {}  # by the job (or pack) they ran in
        for _, job_id, state, index in ordered:
            run = state.runs[index]
            job = f"job {job_id} (trial {state.trial.trial_id}, seed {run.seed})"
            if self.backend.attach(job_id):
                log.info("%s, in flight when the last driver ended: re-attached", job)
            else:
                log.info("%s, in flight when the last driver ended: run again", job)
                rerun.setdefault(run.pack or job_id, []).append((state, index))
        for members in rerun.values():  # a pack as it was: one program, the same values
            first, index = members[0]
            if first.runs[index].pack is not None:
                self._submit_pack(members)
            else:
                self._submit(*members[0])
        for state in [s for s in self.state.pending.values() if s.done]:
            self._tell(state)

    def _cancel_all(self) -> None:
        for state in list(self.state.pending.values()):
            for run in state.runs:
                if (job := run.running_job) is not None:
                    self.backend.cancel(job)
            self._log(Cancel(state.trial.trial_id, self.clock()))

    def _check_failure_rate(self) -> None:
        reason = too_many_failures(self.state.trials, self.conf.failure)
        if reason is not None:
            self._cancel_all()
            self._log_stop(f"aborted: {reason}")
            self._rewrite()
            raise SweepAborted(reason)

    def _rewrite(self) -> None:
        self.outputs.rewrite(self.state.trials, self.state.incumbents, self.state.bests())
