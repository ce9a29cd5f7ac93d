"""The sweep loop: ask, submit, collect, apply the failure policy, tell, persist, resume.

Knows configurations, budgets, seeds, values and jobs; nothing about RL. Every event is
appended to `sweeper_events.jsonl` (fsync'd, one JSON line each) before it takes effect, so a
crash at any point loses nothing that finished: `resume=true` replays the log through a fresh
optimizer (same seed, same ask/tell order, hence the same state), re-attaches or resubmits
pending jobs and continues the job numbering. The derived outputs (trials.jsonl,
incumbent.jsonl, optimization_results.yaml, final_config.yaml) are rewritten atomically after
every tell.

The journal opens with a `header` (what decides the trials: a resume must match it), spends
each job number in an `intent` before the job exists, and is truncated to its last complete
line before a resume appends. One driver holds a sweep at a time (`sweep_lock`); a signal
asks the loop to stop cleanly (`stop_requested`), cancelling the jobs that would die with it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import os
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NoReturn, Protocol

import numpy as np
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB, RandomSearch, Trial, derive_seed
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

EVENTS = "sweeper_events.jsonl"
Optimizer = DEHB | RandomSearch


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def _clock(seconds: float) -> str:
    """h:mm of a duration (rounded up to the minute: an ETA never says 0:00 too early)."""
    minutes = math.ceil(seconds / 60)
    return f"{minutes // 60}:{minutes % 60:02d}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, text: str) -> None:
    """Replace `path` with `text` atomically (temporary file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would: mkstemp's 0600 hides it from others
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class ResumeMismatch(ValueError):
    """A resume with settings that differ from the journal's sweep; the message names one."""


class DriverStopped(RuntimeError):
    """SIGINT or SIGTERM stopped the driver; the journal holds everything to resume."""


class SweepLockedError(RuntimeError):
    """Another live driver holds the sweep dir; the message names it."""


@contextlib.contextmanager
def sweep_lock(sweep_dir: Path) -> Iterator[None]:
    """One driver per sweep dir: an exclusive `flock` on `<sweep>/.lock` while it runs.

    The file names the holder (pid, host, start). The kernel releases the lock when its
    process dies however it dies, so a lock left by a killed or requeued driver is simply
    taken over; only a live holder refuses the newcomer.
    """
    path = sweep_dir / ".lock"
    sweep_dir.mkdir(parents=True, exist_ok=True)
    handle = path.open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "a driver that has not written its name yet"
        handle.close()
        raise SweepLockedError(
            f"{sweep_dir} is in use by another driver ({holder}); let it finish or stop it "
            "first (a killed driver's lock is taken over by the next one)"
        ) from None
    handle.seek(0)
    previous = handle.read().strip()
    if previous:
        log.info("taking over the lock of %s, whose driver is gone (%s)", sweep_dir, previous)
    handle.seek(0)
    handle.truncate()
    handle.write(
        f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
    )
    handle.flush()
    try:
        yield
    finally:
        handle.truncate(0)
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()


class Journal:
    """The append-only event log of a sweep."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)

    def append(self, event: dict[str, Any], durable: bool = False) -> None:
        """Append one event, flushed to the OS at once: it survives the driver's kill -9.

        With `durable` it is also fsync'd, so it survives the machine's crash (tells are).
        """
        with self.path.open("a") as handle:
            handle.write(json.dumps(event, allow_nan=True) + "\n")
            handle.flush()
            if durable:
                os.fsync(handle.fileno())

    def read(self, repair: bool = False) -> list[dict[str, Any]]:
        """All complete events.

        A torn tail (a line cut short, undecodable or NUL-filled by a crash, and anything
        after it that is no better) is dropped with a warning naming the file and line; with
        `repair` the file is also truncated there, so the next append starts a clean line.
        A bad line followed by good ones is not a crash but damage: `JournalError`.
        """
        if not self.path.is_file():
            return []
        data = self.path.read_bytes()
        events: list[dict[str, Any]] = []
        good_end = 0  # byte offset just past the last good line
        first_bad: int | None = None
        offset = 0
        for number, line in enumerate(data.splitlines(keepends=True), start=1):
            event = _decode(line)
            if event is None:
                first_bad = first_bad or number
            elif first_bad is not None:
                raise JournalError(
                    f"{self.path} line {first_bad} is damaged but later lines are intact; "
                    "it was not torn by a crash: restore the file or start a new sweep dir"
                )
            else:
                events.append(event)
                good_end = offset + len(line)
            offset += len(line)
        if first_bad is not None:
            log.warning(
                "%s line %d is incomplete or unreadable (a crash while writing); dropped%s",
                self.path,
                first_bad,
                ", file truncated there" if repair else "",
            )
            if repair:
                with self.path.open("r+b") as handle:
                    handle.truncate(good_end)
                    os.fsync(handle.fileno())
        return events


class JournalError(ValueError):
    """The event log is damaged in a way a crash cannot explain; the message names the line."""


def _decode(line: bytes) -> dict[str, Any] | None:
    """One complete journal line as an event, or None when it is torn or unreadable."""
    if not line.endswith(b"\n") or b"\x00" in line:
        return None
    try:
        event = json.loads(line)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return event if isinstance(event, dict) and "type" in event else None


# --------------------------------------------------------------------------------------------
# Jobs and their outcomes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    """What one job produced: its raw value(s), or the error that failed it."""

    ok: bool
    values: tuple[float, ...] = ()
    error: str | None = None
    job_dir: str | None = None
    # False when the task said the configuration can never run (an exception whose
    # `retryable` attribute is False): recorded as infeasible, never retried.
    retryable: bool = True


def outcome_from_return(job_return: Any, n_values: int) -> Outcome:
    """An Outcome from a Hydra `JobReturn`: failed on exception, wrong length, NaN or inf."""
    from hydra.core.utils import JobStatus

    job_dir = None
    if job_return.hydra_cfg is not None:
        job_dir = str(job_return.hydra_cfg.hydra.runtime.output_dir)
    if job_return.status != JobStatus.COMPLETED:
        error = job_return._return_value  # the exception run_job captured
        return Outcome(
            False,
            error=f"{type(error).__name__}: {error}",
            job_dir=job_dir,
            retryable=getattr(error, "retryable", True) is not False,
        )
    raw = job_return.return_value
    values = list(raw) if isinstance(raw, list | tuple) else [raw]
    if len(values) != n_values:
        return Outcome(
            False, error=f"expected {n_values} value(s), the task returned {raw!r}", job_dir=job_dir
        )
    try:
        floats = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        return Outcome(False, error=f"the task returned a non-number: {raw!r}", job_dir=job_dir)
    if not all(math.isfinite(v) for v in floats):
        return Outcome(
            False, error=f"the task returned a non-finite value: {raw!r}", job_dir=job_dir
        )
    return Outcome(True, values=floats, job_dir=job_dir)


class Backend(Protocol):
    """Runs jobs; `async_` backends keep many in flight, batch backends run a list and return."""

    async_: bool
    jobs_outlive_driver: bool  # True: left running on a stop, re-attached on resume (SLURM)

    def submit(self, overrides: list[str], job_num: int) -> str: ...
    def poll(self) -> list[tuple[str, Outcome]]: ...
    def cancel(self, job_id: str) -> None: ...
    def attach(self, job_id: str) -> bool: ...
    def run_batch(self, batch: list[tuple[list[str], int]]) -> list[Outcome]: ...


# --------------------------------------------------------------------------------------------
# Sweep state
# --------------------------------------------------------------------------------------------


@dataclass
class SeedRun:
    """One (trial, seed) unit of work: a job per attempt."""

    seed: int | tuple[int, ...]
    attempt: int = 0
    job_id: str | None = None
    job_num: int | None = None
    outcome: Outcome | None = None
    started: float | None = None
    finished: float | None = None
    errors: list[str] = field(default_factory=list)


@dataclass
class TrialState:
    """A trial between ask and tell."""

    trial: Trial
    overrides: list[str]
    runs: list[SeedRun]
    asked_at: float

    @property
    def done(self) -> bool:
        return all(r.outcome is not None for r in self.runs)


@dataclass(frozen=True)
class Settings:
    """The sweeper configuration the loop needs, as plain values."""

    direction: str
    seeds: tuple[int, ...]
    seed_key: str
    seed_mode: str
    fidelity_key: str
    n_workers: int
    max_trials: int | None
    max_env_steps: int | None
    max_wall_s: float | None
    on_exhaustion: str
    max_retries: int
    failed_value: str
    max_failure_rate: float
    min_trials_for_abort: int
    failed_fitness: float
    poll_interval_s: float
    sweep_seed: int
    random_weights: dict[str, Any]
    max_batch_size: int | None
    planned_env_steps: int | None = None  # the whole sweep's cost when known (for the ETA)
    incumbent: str = "full_budget"  # or any_fidelity: where the incumbent is taken

    @property
    def sign(self) -> float:
        """Internal fitness = sign * raw value (DEHB minimises)."""
        return 1.0 if self.direction == "minimize" else -1.0


def format_value(value: Any) -> str:
    """A parameter value in Hydra's override grammar."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    text = str(value)
    return (
        text
        if text.replace("_", "").replace(".", "").isalnum()
        else "'" + text.replace("'", "\\'") + "'"
    )


def draw_random_weights(
    spec: dict[str, Any], config: dict[str, Any], sweep_seed: int
) -> dict[str, float]:
    """Reward weights drawn uniformly in their ranges, seeded by the configuration (DEHB/RS).

    `spec` maps a parameter path to `[low, high]`; the same hyperparameters always get the
    same weights, whatever the seed or budget.
    """
    rng = np.random.default_rng(derive_seed(config, sweep_seed))
    out = {}
    for name in sorted(spec):
        low, high = (float(x) for x in spec[name])
        if low > high:
            raise ValueError(f"`hydra.sweeper.random_weights.{name}`: low {low} > high {high}")
        out[name] = float(rng.uniform(low, high))
    return out


class SweepLoop:
    """One sweep: the optimizer, a backend, the journal and the limits and failure policy."""

    def __init__(
        self,
        optimizer: Optimizer,
        backend: Backend,
        settings: Settings,
        sweep_dir: Path,
        schedule: Schedule,
        write_final_config: Callable[[list[str]], None],
        fixed_overrides: Sequence[str] = (),
        header: dict[str, Any] | None = None,
    ) -> None:
        self.opt = optimizer
        self.fixed_overrides = list(fixed_overrides)
        # everything that decides the trials; a resume must match it (limits may change)
        self.header = json.loads(json.dumps(header)) if header is not None else None
        self.backend = backend
        self.s = settings
        self.sweep_dir = sweep_dir
        self.schedule = schedule
        self.write_final_config = write_final_config
        self.journal = Journal(sweep_dir / EVENTS)
        self.pending: dict[int, TrialState] = {}
        self.job_to_run: dict[str, tuple[int, int]] = {}
        self.finished: list[dict[str, Any]] = []
        self.incumbents: list[dict[str, Any]] = []
        self.next_job_num = 0
        self.reserved_steps = 0
        self.start = time.time()
        self.elapsed_before = 0.0
        self.worst_raw: float | None = None
        self.exhausted = False
        self.seconds_per_step = 0.0
        self.stop_requested: str | None = None  # set by a signal handler: stop cleanly

    # ---- resume ----------------------------------------------------------------------------

    def replay(self) -> None:
        """Rebuild the state from the journal (resume), checking every ask reproduces."""
        for event in self.journal.read(repair=True):
            kind = event["type"]
            if kind == "header":
                self._check_header(event["sweep"])
            elif kind == "ask":
                trial = self._ask_logged(event)
                self.pending[trial.trial_id] = TrialState(
                    trial,
                    event["overrides"],
                    [SeedRun(_seed(s)) for s in event["seeds"]],
                    event["time"],
                )
                self.reserved_steps += event["reserved_steps"]
            elif kind == "submit":
                run = self.pending[event["trial_id"]].runs[event["run"]]
                run.job_id, run.job_num, run.attempt, run.started = (
                    event["job_id"],
                    event["job_num"],
                    event["attempt"],
                    event["time"],
                )
                run.errors = list(event.get("errors", []))
                self.job_to_run[run.job_id] = (event["trial_id"], event["run"])
                self.next_job_num = max(self.next_job_num, event["job_num"] + 1)
            elif kind == "result":
                run = self.pending[event["trial_id"]].runs[event["run"]]
                run.outcome = Outcome(
                    event["ok"],
                    tuple(event["values"]),
                    event["error"],
                    event["job_dir"],
                    event.get("retryable", True),
                )
                run.finished = event["time"]
                run.errors = list(event.get("errors", []))
            elif kind == "intent":
                self.next_job_num = max(self.next_job_num, event["job_num"] + 1)
            elif kind == "reserve":
                self.reserved_steps += event["steps"]
            elif kind == "tell":
                self._apply_tell(event)
            elif kind == "cancel":  # as live: the trial leaves the pending set, untold
                self.pending.pop(event["trial_id"], None)
            elif kind == "stop":
                self.elapsed_before = event["elapsed_s"]
        self.start = time.time() - self.elapsed_before
        self._write_outputs()  # the line files now match the log exactly
        log.info(
            "resumed %s: %d trials finished, %d pending, next job #%d",
            self.sweep_dir,
            len(self.finished),
            len(self.pending),
            self.next_job_num,
        )

    def _check_header(self, logged: dict[str, Any]) -> None:
        """Refuse to resume a different sweep, naming the first setting that differs."""
        if self.header is None:
            return
        for key in sorted(set(logged) | set(self.header)):
            if logged.get(key) != self.header.get(key):
                raise ResumeMismatch(
                    f"resume refused: `{key}` was {logged.get(key)!r} in {self.journal.path}, "
                    f"now {self.header.get(key)!r}. A resume continues the same sweep (only "
                    "limits may change); start a new hydra.sweep.dir for different settings"
                )

    def _ask_logged(self, event: dict[str, Any]) -> Trial:
        trial = self.opt.ask()
        logged = event["trial"]
        if (
            trial is None
            or trial.trial_id != logged["trial_id"]
            or list(trial.vector) != logged["vector"]
            or trial.config != logged["config"]
            or trial.budget != logged["budget"]
        ):
            raise RuntimeError(
                f"resume mismatch at trial {logged['trial_id']}: the sweep configuration or code "
                "changed since the log was written; resume only with the same configuration"
            )
        return trial

    # ---- the loop --------------------------------------------------------------------------

    def run(self) -> None:
        """Run until the optimizer is finished or a limit is reached; never hangs on failures.

        Raises:
            DriverStopped: after `stop_requested` was set (SIGINT, SIGTERM): journaled, local
                jobs cancelled, so `resume=true` continues without a job running twice.
        """
        if not self.finished:
            self._write_outputs()  # a fresh sweep: empty line files to append to
        if self.header is not None and not self.journal.path.exists():
            self.journal.append(
                {"type": "header", "time": time.time(), "sweep": self.header}, durable=True
            )
        self._resume_pending()
        while True:
            if self.stop_requested:
                self._stop()
            self._fill()
            self._check_failure_rate()
            if self._busy():
                self._collect()
                self._check_failure_rate()
                if self._wall_exceeded() and self.s.on_exhaustion == "cancel":
                    self._cancel_all()
                    break
                continue
            if self.exhausted or self.opt.next_budget() is None:
                break
        self.journal.append(
            {"type": "stop", "time": time.time(), "elapsed_s": time.time() - self.start}
        )
        self._write_outputs()

    def _stop(self) -> NoReturn:
        """Stop on request: cancel the jobs that would die with us, journal, say so, raise."""
        kept = self.backend.jobs_outlive_driver
        cancelled = 0
        for state in self.pending.values():
            for run in state.runs:
                if run.outcome is None and run.job_id is not None and not kept:
                    self.backend.cancel(run.job_id)
                    cancelled += 1
        self.journal.append(
            {
                "type": "stop",
                "time": time.time(),
                "elapsed_s": time.time() - self.start,
                "reason": self.stop_requested,
            },
            durable=True,
        )
        self._write_outputs()
        raise DriverStopped(
            f"stopped by {self.stop_requested} with {len(self.finished)} trials finished: "
            + (
                "jobs in flight left running, to be re-attached"
                if kept
                else f"{cancelled} job(s) in flight cancelled, to be run again"
            )
            + " on resume (hydra.sweeper.resume=true)"
        )

    def _busy(self) -> bool:
        return any(r.outcome is None for st in self.pending.values() for r in st.runs)

    def _n_in_flight(self) -> int:
        return sum(
            r.outcome is None and r.job_id is not None
            for st in self.pending.values()
            for r in st.runs
        )

    def _wall_exceeded(self) -> bool:
        return self.s.max_wall_s is not None and time.time() - self.start >= self.s.max_wall_s

    def _can_start(self, budget: int) -> bool:
        cost = budget * len(self.s.seeds)
        if self.s.max_trials is not None and len(self.opt.trials) >= self.s.max_trials:
            return False
        if self.s.max_env_steps is not None and self.reserved_steps + cost > self.s.max_env_steps:
            return False
        if self.s.max_wall_s is not None:
            expected = self.seconds_per_step * budget
            if time.time() - self.start + expected > self.s.max_wall_s:
                return False
        return True

    def _unsubmitted(self) -> list[tuple[int, int]]:
        return [
            (t, i)
            for t, st in sorted(self.pending.items())
            for i, r in enumerate(st.runs)
            if r.outcome is None and r.job_id is None
        ]

    def _fill(self) -> None:
        """Start work up to the worker limit: unsubmitted seeds first, then new trials."""
        capacity = (
            self.s.n_workers if self.backend.async_ else (self.s.max_batch_size or self.s.n_workers)
        )
        batch: list[tuple[int, int]] = []
        while self._n_in_flight() + len(batch) < capacity:
            waiting = [w for w in self._unsubmitted() if w not in batch]
            if waiting:
                if self.backend.async_:
                    self._submit(self.pending[waiting[0][0]], waiting[0][1])
                else:
                    batch.append(waiting[0])
                continue
            if self.exhausted:
                break
            budget = self.opt.next_budget()
            if budget is None:  # finished, or everything left waits for results in flight
                break
            if not self._can_start(budget):
                self.exhausted = True
                log.info(
                    "limit reached: no new trials; %s in-flight work",
                    "draining" if self.s.on_exhaustion == "drain" else "cancelling",
                )
                if self.s.on_exhaustion == "cancel":
                    self._cancel_all()
                break
            self._ask()
        if batch:
            self._run_batch(batch)

    def _ask(self) -> TrialState:
        trial = self.opt.ask()
        assert trial is not None  # next_budget said one is ready
        overrides = [f"{k}={format_value(v)}" for k, v in sorted(trial.config.items())]
        if self.s.random_weights:
            weights = draw_random_weights(self.s.random_weights, trial.config, self.s.sweep_seed)
            overrides += [f"{k}={format_value(v)}" for k, v in weights.items()]
        overrides.append(f"{self.s.fidelity_key}={trial.budget}")
        seeds: list[int | tuple[int, ...]] = (
            [tuple(self.s.seeds)] if self.s.seed_mode == "all" else list(self.s.seeds)
        )
        reserved = trial.budget * len(self.s.seeds)
        self.reserved_steps += reserved
        now = time.time()
        self.journal.append(
            {
                "type": "ask",
                "time": now,
                "trial": asdict(trial),
                "overrides": overrides,
                "seeds": [list(s) if isinstance(s, tuple) else s for s in seeds],
                "reserved_steps": reserved,
            }
        )
        state = TrialState(trial, overrides, [SeedRun(s) for s in seeds], now)
        self.pending[trial.trial_id] = state
        return state

    def _job_overrides(self, state: TrialState, run: SeedRun) -> list[str]:
        if isinstance(run.seed, tuple):
            seed_text = "[" + ",".join(str(s) for s in run.seed) + "]"
        else:
            seed_text = str(run.seed)
        return [*self.fixed_overrides, *state.overrides, f"{self.s.seed_key}={seed_text}"]

    def _submit(self, state: TrialState, index: int) -> None:
        run = state.runs[index]
        job_num = self.next_job_num
        self.next_job_num += 1
        # the number is spent before the job exists: a crash between launch and the submit
        # event can never give one job number (and its dir) to two jobs
        overrides = self._job_overrides(state, run)
        self.journal.append(
            {"type": "intent", "job_num": job_num, "overrides": overrides}, durable=True
        )
        job_id = self.backend.submit(overrides, job_num)
        run.job_id, run.job_num, run.started = job_id, job_num, time.time()
        self.job_to_run[job_id] = (state.trial.trial_id, index)
        self.journal.append(
            {
                "type": "submit",
                "time": run.started,
                "trial_id": state.trial.trial_id,
                "run": index,
                "job_id": job_id,
                "job_num": job_num,
                "attempt": run.attempt,
                "errors": run.errors,
            }
        )

    def _run_batch(self, batch: list[tuple[int, int]]) -> None:
        jobs = []
        for trial_id, index in batch:
            run = self.pending[trial_id].runs[index]
            run.job_num, run.job_id, run.started = (
                self.next_job_num,
                f"batch_{self.next_job_num}",
                time.time(),
            )
            self.next_job_num += 1
            self.journal.append(
                {
                    "type": "submit",
                    "time": run.started,
                    "trial_id": trial_id,
                    "run": index,
                    "job_id": run.job_id,
                    "job_num": run.job_num,
                    "attempt": run.attempt,
                    "errors": run.errors,
                }
            )
            jobs.append((self._job_overrides(self.pending[trial_id], run), run.job_num))
        outcomes = self.backend.run_batch(jobs)
        for (trial_id, index), outcome in zip(batch, outcomes, strict=True):
            self._record(trial_id, index, outcome)

    def _collect(self) -> None:
        if not self.backend.async_:
            return  # batches finish inside _fill; failed seeds wait there for their retry
        finished = self.backend.poll()
        if not finished:
            time.sleep(self.s.poll_interval_s)
        for job_id, outcome in finished:
            if job_id in self.job_to_run:
                self._record(*self.job_to_run.pop(job_id), outcome)

    def _record(self, trial_id: int, index: int, outcome: Outcome) -> None:
        state = self.pending[trial_id]
        run = state.runs[index]
        now = time.time()
        if not outcome.ok:
            run.errors.append(outcome.error or "unknown error")
            if (
                outcome.retryable
                and run.attempt < self.s.max_retries
                and not (self.exhausted and self.s.on_exhaustion == "cancel")
            ):
                log.warning(
                    "trial %d seed %s failed (attempt %d): %s; retrying",
                    trial_id,
                    run.seed,
                    run.attempt + 1,
                    outcome.error,
                )
                extra = state.trial.budget * (len(run.seed) if isinstance(run.seed, tuple) else 1)
                self.reserved_steps += extra  # a retry spends its budget again
                self.journal.append(
                    {"type": "reserve", "time": now, "trial_id": trial_id, "steps": extra}
                )
                run.attempt += 1
                run.job_id = None  # _fill resubmits it
                return
        run.outcome, run.finished = outcome, now
        if outcome.ok and run.started is not None and state.trial.budget > 0:
            per_step = (now - run.started) / state.trial.budget
            self.seconds_per_step = max(self.seconds_per_step, per_step)
        self.journal.append(
            {
                "type": "result",
                "time": now,
                "trial_id": trial_id,
                "run": index,
                "ok": outcome.ok,
                "values": list(outcome.values),
                "error": outcome.error,
                "job_dir": outcome.job_dir,
                "errors": run.errors,
                "retryable": outcome.retryable,
            }
        )
        if state.done:
            self._tell(state)

    def _tell(self, state: TrialState) -> None:
        values = [
            v
            for r in state.runs
            if r.outcome is not None and r.outcome.ok
            for v in r.outcome.values
        ]
        failed = [r.outcome for r in state.runs if r.outcome is not None and not r.outcome.ok]
        if failed:
            raw = self._failure_value()
            # Infeasible: the task refused the configuration itself; it says nothing about
            # the health of the sweep, so it does not count towards the failure rate.
            status = "failed" if any(o.retryable for o in failed) else "infeasible"
        else:
            raw = float(np.mean(values))  # _apply_tell updates the worst value seen
            status = "ok"
        fitness = self.s.sign * raw if raw is not None else self.s.failed_fitness
        event = {
            "type": "tell",
            "time": time.time(),
            "trial_id": state.trial.trial_id,
            "status": status,
            "value": raw,
            "fitness": fitness,
            "seed_values": values,
            "errors": [e for r in state.runs for e in r.errors],
        }
        self.journal.append(event, durable=True)
        changed = self._apply_tell(event)
        self._append_outputs(changed)
        self._progress()

    def _failure_value(self) -> float | None:
        if self.s.failed_value == "worst":
            return self.worst_raw
        return float(self.s.failed_value)

    def _apply_tell(self, event: dict[str, Any]) -> bool:
        """Apply a tell to the optimizer and the records; True if the incumbent changed."""
        state = self.pending.pop(event["trial_id"])
        for run in state.runs:
            if run.job_id is not None:
                self.job_to_run.pop(run.job_id, None)
        self.opt.tell(state.trial.trial_id, float(event["fitness"]))
        if event["status"] == "ok":
            raw = float(event["value"])
            self.worst_raw = (
                raw
                if self.worst_raw is None
                else (max(self.worst_raw, raw) if self.s.sign > 0 else min(self.worst_raw, raw))
            )
        trial = state.trial
        record = {
            "trial_id": trial.trial_id,
            "config": trial.config,
            "bracket": trial.bracket,
            "rung": trial.rung,
            "budget": trial.budget,
            "origin": trial.origin,
            "seeds": [list(r.seed) if isinstance(r.seed, tuple) else r.seed for r in state.runs],
            "seed_values": event["seed_values"],
            "value": event["value"],
            "fitness": event["fitness"],
            "direction": self.s.direction,
            "cost": trial.budget * len(self.s.seeds),
            "status": event["status"],
            "errors": event["errors"],
            "retries": sum(r.attempt for r in state.runs),
            "job_ids": [r.job_id for r in state.runs],
            "job_nums": [r.job_num for r in state.runs],
            "job_dirs": [
                self._relative(r.outcome.job_dir) if r.outcome else None for r in state.runs
            ],
            "asked_at": state.asked_at,
            "told_at": event["time"],
            "overrides": state.overrides,
        }
        self.finished.append(record)
        best = self.best()
        if best is not None and (
            not self.incumbents or self.incumbents[-1]["trial_id"] != best[0].trial_id
        ):
            spent = sum(r["cost"] for r in self.finished)
            self.incumbents.append(
                {
                    "trial_id": best[0].trial_id,
                    "config": best[0].config,
                    "value": self.s.sign * best[1],
                    "fitness": best[1],
                    "budget": best[0].budget,
                    "cumulative_cost": spent,
                    "wall_s": event["time"] - self.start,
                    "n_trials": len(self.finished),
                }
            )
            return True
        return False

    def _resume_pending(self) -> None:
        """Re-attach the jobs a killed driver left in flight, or resubmit them in their order.

        Runs that were never submitted wait for `_fill`, as they did before the crash.
        """
        in_flight = sorted(
            (
                (run.job_num or 0, state, index)
                for state in self.pending.values()
                for index, run in enumerate(state.runs)
                if run.outcome is None and run.job_id is not None
            ),
            key=lambda item: item[0],
        )
        for _, state, index in in_flight:
            run = state.runs[index]
            assert run.job_id is not None
            if self.backend.async_ and self.backend.attach(run.job_id):
                self.job_to_run[run.job_id] = (state.trial.trial_id, index)
            elif self.backend.async_:
                self._submit(state, index)
            else:
                run.job_id = None  # a batch never outlives its driver: _fill runs it again
        for state in [s for s in self.pending.values() if s.done]:
            self._tell(state)

    def _cancel_all(self) -> None:
        for state in list(self.pending.values()):
            for run in state.runs:
                if run.outcome is None and run.job_id is not None:
                    self.backend.cancel(run.job_id)
                    self.job_to_run.pop(run.job_id, None)
            self.journal.append(
                {"type": "cancel", "time": time.time(), "trial_id": state.trial.trial_id}
            )
            del self.pending[state.trial.trial_id]

    def _check_failure_rate(self) -> None:
        failed = [r for r in self.finished if r["status"] == "failed"]
        n = len(self.finished)
        if n >= self.s.min_trials_for_abort and len(failed) > self.s.max_failure_rate * n:
            self._cancel_all()
            self._write_outputs()
            details = "; ".join(
                f"trial {r['trial_id']}: {r['errors'][-1] if r['errors'] else '?'}"
                for r in failed[:5]
            )
            raise RuntimeError(
                f"sweep aborted: {len(failed)} of {n} trials failed, more than "
                f"max_failure_rate={self.s.max_failure_rate}: {details}"
            )

    # ---- outputs ---------------------------------------------------------------------------

    def _progress(self) -> None:
        """One line per finished trial: it, the best so far, the counts and the ETA.

        `trial 17 (b1 r2, 90) ok 3.21 | best 0.61 (t12, full) 0.55 (t9, any) | 18 done,
        2 in flight, 1 failed | 1,710 steps, 42% of plan, ETA 0:12`
        """
        record = self.finished[-1]
        spent = sum(r["cost"] for r in self.finished)
        value = "-" if record["value"] is None else f"{record['value']:.4g}"
        parts = [
            f"trial {record['trial_id']} (b{record['bracket']} r{record['rung']}, "
            f"{record['budget']:,}) {record['status']} {value}"
        ]
        bests = []
        for name, any_fidelity in (("full", False), ("any", True)):
            best = self.opt.incumbent(any_fidelity=any_fidelity)
            if best is not None:
                bests.append(f"{self.s.sign * best[1]:.4g} (t{best[0].trial_id}, {name})")
        parts.append("best " + (" ".join(bests) if bests else "none yet"))
        n_failed = sum(r["status"] != "ok" for r in self.finished)
        parts.append(
            f"{len(self.finished)} done, {self._n_in_flight()} in flight, {n_failed} failed"
        )
        steps = f"{spent:,} steps"
        totals = [t for t in (self.s.max_env_steps, self.s.planned_env_steps) if t]
        if totals and spent:
            total = min(totals)
            remaining = (time.time() - self.start) * max(0, total - spent) / spent
            steps += f", {100 * spent / total:.0f}% of plan, ETA {_clock(remaining)}"
        parts.append(steps)
        log.info("[sweep] %s", " | ".join(parts))

    def _append_outputs(self, incumbent_changed: bool) -> None:
        """After a tell: append to the line files; rewrite result files if the incumbent moved."""
        with (self.sweep_dir / "trials.jsonl").open("a") as handle:
            handle.write(json.dumps(self.finished[-1], allow_nan=True) + "\n")
        if incumbent_changed:
            with (self.sweep_dir / "incumbent.jsonl").open("a") as handle:
                handle.write(json.dumps(self.incumbents[-1], allow_nan=True) + "\n")
            self._write_results()

    def _write_outputs(self) -> None:
        """Rewrite every output from the state (fresh start, after a resume, at the end)."""
        write_atomic(
            self.sweep_dir / "trials.jsonl",
            "".join(json.dumps(r, allow_nan=True) + "\n" for r in self.finished),
        )
        write_atomic(
            self.sweep_dir / "incumbent.jsonl",
            "".join(json.dumps(r, allow_nan=True) + "\n" for r in self.incumbents),
        )
        self._write_results()

    def _relative(self, job_dir: str | None) -> str | None:
        """A job dir inside the sweep dir as a path relative to it: a moved sweep keeps it."""
        if job_dir is None:
            return None
        path, root = Path(job_dir).resolve(), self.sweep_dir.resolve()
        return str(path.relative_to(root)) if path.is_relative_to(root) else job_dir

    def best(self) -> tuple[Trial, float] | None:
        """The incumbent under the configured rule (`hydra.sweeper.incumbent`)."""
        return self.opt.incumbent(any_fidelity=self.s.incumbent == "any_fidelity")

    def _write_results(self) -> None:
        best = self.best()
        if best is None:
            return
        trial, fitness = best
        record = next(r for r in self.finished if r["trial_id"] == trial.trial_id)

        def summary(rule_best: tuple[Trial, float] | None) -> dict[str, Any] | None:
            if rule_best is None:
                return None
            return {
                "trial_id": rule_best[0].trial_id,
                "budget": rule_best[0].budget,
                "value": self.s.sign * rule_best[1],
                "params": dict(rule_best[0].config),
            }

        results = {
            "name": "dehb" if isinstance(self.opt, DEHB) else "random",
            "incumbent_rule": self.s.incumbent,
            "best_params": dict(trial.config),
            "best_value": self.s.sign * fitness,
            "direction": self.s.direction,
            "trial_id": trial.trial_id,
            "budget": trial.budget,
            "overrides": record["overrides"],
            "full_budget_best": summary(self.opt.incumbent()),
            "any_fidelity_best": summary(self.opt.incumbent(any_fidelity=True)),
        }
        write_atomic(
            self.sweep_dir / "optimization_results.yaml",
            OmegaConf.to_yaml(OmegaConf.create(results)),
        )
        self.write_final_config(record["overrides"])


def _seed(value: Any) -> int | tuple[int, ...]:
    return tuple(value) if isinstance(value, list) else int(value)


def _check_limits(conf: DictConfig) -> None:
    """Every numeric knob in its range, naming the key (nonsense never runs silently)."""

    def at_least(key: str, value: Any, low: float, strict: bool = False) -> None:
        if value is not None and (value <= low if strict else value < low):
            bound = f"> {low}" if strict else f">= {low}"
            raise ValueError(f"`hydra.sweeper.{key}` is {value}; it must be {bound}")

    at_least("limits.brackets", conf.limits.brackets, 1)
    at_least("limits.n_trials", conf.limits.n_trials, 1)
    at_least("limits.env_steps", conf.limits.env_steps, 1)
    at_least("limits.wall_time_s", conf.limits.wall_time_s, 0, strict=True)
    at_least("failure.max_retries", conf.failure.max_retries, 0)
    at_least("failure.min_trials", conf.failure.min_trials, 1)
    at_least("poll_interval_s", conf.poll_interval_s, 0)
    at_least("max_batch_size", conf.max_batch_size, 1)
    if "de" in conf:
        at_least("de.mutation_factor", conf.de.mutation_factor, 0, strict=True)
        if not 0.0 <= float(conf.de.crossover_prob) <= 1.0:
            raise ValueError(
                f"`hydra.sweeper.de.crossover_prob` is {conf.de.crossover_prob}; it must be in "
                "[0, 1]"
            )


def settings_from(conf: DictConfig) -> Settings:
    """Settings from the sweeper config (validated)."""
    seeds = tuple(int(s) for s in conf.seeds["values"])
    if not seeds:
        raise ValueError("`hydra.sweeper.seeds.values` is empty; give at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(
            f"`hydra.sweeper.seeds.values` {list(seeds)} repeats a seed: every configuration "
            "would train twice on it"
        )
    _check_limits(conf)
    if conf.direction not in ("minimize", "maximize"):
        raise ValueError(
            f"`hydra.sweeper.direction` is {conf.direction!r}; allowed: minimize, maximize"
        )
    if conf.seeds.mode not in ("per_seed", "all"):
        raise ValueError(
            f"`hydra.sweeper.seeds.mode` is {conf.seeds.mode!r}; allowed: per_seed, all"
        )
    if conf.limits.on_exhaustion not in ("drain", "cancel"):
        raise ValueError(
            f"`hydra.sweeper.limits.on_exhaustion` is {conf.limits.on_exhaustion!r}; "
            "allowed: drain, cancel"
        )
    failed_value = str(conf.failure.failed_value)
    if failed_value != "worst":
        try:
            float(failed_value)
        except ValueError as err:
            raise ValueError(
                f"`hydra.sweeper.failure.failed_value` is {failed_value!r}; "
                "allowed: worst or a number"
            ) from err
    if not 0.0 <= float(conf.failure.max_failure_rate) <= 1.0:
        raise ValueError("`hydra.sweeper.failure.max_failure_rate` must be in [0, 1]")
    if conf.incumbent not in ("full_budget", "any_fidelity"):
        raise ValueError(
            f"`hydra.sweeper.incumbent` is {conf.incumbent!r}; allowed: full_budget, any_fidelity"
        )
    n_workers = int(conf.n_workers) if conf.n_workers is not None else (os.cpu_count() or 1)
    if n_workers < 1:
        raise ValueError(f"`hydra.sweeper.n_workers` ({n_workers}) must be >= 1")
    return Settings(
        direction=str(conf.direction),
        seeds=seeds,
        seed_key=str(conf.seeds.key),
        seed_mode=str(conf.seeds.mode),
        fidelity_key=str(conf.fidelity.key),
        n_workers=n_workers,
        max_trials=conf.limits.n_trials,
        max_env_steps=conf.limits.env_steps,
        max_wall_s=conf.limits.wall_time_s,
        on_exhaustion=str(conf.limits.on_exhaustion),
        max_retries=int(conf.failure.max_retries),
        failed_value=failed_value,
        max_failure_rate=float(conf.failure.max_failure_rate),
        min_trials_for_abort=int(conf.failure.min_trials),
        failed_fitness=float(conf.failed_fitness),
        poll_interval_s=float(conf.poll_interval_s),
        sweep_seed=int(conf.seed),
        random_weights=OmegaConf.to_container(conf.random_weights, resolve=True),  # type: ignore[arg-type]
        max_batch_size=conf.max_batch_size,
        incumbent=str(conf.incumbent),
    )
