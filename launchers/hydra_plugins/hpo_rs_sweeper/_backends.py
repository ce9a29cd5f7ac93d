"""Where jobs run: submitit directly (asynchronous), or any Hydra launcher in batches.

The asynchronous backend submits the submitit launcher plugin's own job callable (so every
job gets Hydra's job dir and `.hydra/` files exactly as with `hydra/launcher=submitit_*`),
configured from that launcher's own config keys; it only replaces the launcher's
"submit a batch and wait for all" with "submit one, poll many".
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from hydra.core.singleton import Singleton
from hydra.core.utils import configure_log
from hydra.plugins.launcher import Launcher
from hydra_plugins.hpo_rs_sweeper._pack import Launch, PackJob, member_id, pack_of
from hydra_plugins.hpo_rs_sweeper._processes import stop_local_job, stop_orphan, stop_tasks_of
from omegaconf import OmegaConf

log = logging.getLogger(__name__)

_INIT_KEYS = {"submitit_folder", "max_num_timeout"}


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
    # env steps the job trained (all its seeds), when the task reports them; else the budget
    env_steps: int | None = None


def outcome_from_return(job_return: Any, n_values: int) -> Outcome:
    """An Outcome from a Hydra `JobReturn`: failed on exception, wrong length, NaN or inf.

    A task returns its value (a number, or one per seed), or a mapping `{"values": <that>,
    "env_steps": <int>}` that also says how many env steps the job trained: its trial's cost
    and the env-step limit then count those instead of the nominal budget.
    """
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
    env_steps = None
    if isinstance(raw, Mapping):
        env_steps = raw.get("env_steps")
        if (
            set(raw) - {"values", "env_steps"}
            or "values" not in raw
            or not (env_steps is None or (isinstance(env_steps, int) and env_steps >= 0))
        ):
            return Outcome(
                False,
                error=f"the task returned {raw!r}; a mapping needs `values` and may have "
                "`env_steps` (an int >= 0), nothing else",
                job_dir=job_dir,
            )
        raw = raw["values"]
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
    return Outcome(True, values=floats, job_dir=job_dir, env_steps=env_steps)


def job_outcomes(
    job_id: str, members: Sequence[str] | None, job_return: Any, n_values: int
) -> list[tuple[str, Outcome]]:
    """A finished job's outcome, or each member's of a packed one (its returns, in order)."""
    if members is None:
        return [(job_id, outcome_from_return(job_return, n_values))]
    return [(m, outcome_from_return(job_return[_index(m)], n_values)) for m in members]


def failed_job(job_id: str, members: Sequence[str] | None, error: str) -> list[tuple[str, Outcome]]:
    """A job that left no return (killed, timed out, its worker dead): each run failed."""
    failed = Outcome(False, error=error)
    return [(m, failed) for m in members or [job_id]]


class Backend(Protocol):
    """Runs jobs: submit returns at once, `poll` reports what finished since the last call.

    One protocol for both modes: an asynchronous backend keeps its jobs in flight between
    polls; a batch backend queues its submits and runs them all inside the next `poll`.
    """

    jobs_outlive_driver: bool  # True: left running on a stop, re-attached on resume (SLURM)

    def submit(self, overrides: list[str], job_num: int) -> str:
        """Start (or queue) one job; returns its id."""
        ...

    def submit_pack(self, members: Sequence[Launch]) -> tuple[str, list[str]]:
        """Start (or queue) one packed job of `members`; returns its id and its members' ids."""
        ...

    def poll(self) -> list[tuple[str, Outcome]]:
        """The jobs finished since the last poll, with their outcomes (failures included).

        A packed job reports each member under its own id.
        """
        ...

    def cancel(self, job_id: str) -> None:
        """Cancel a job in flight (or queued)."""
        ...

    def attach(self, job_id: str) -> bool:
        """Re-attach a job of an earlier driver (resume); False when it must be resubmitted."""
        ...

    def close(self) -> None:
        """Release what the backend holds once the sweep is done (a warm pool's processes)."""
        ...


def is_submitit_launcher(launcher: Launcher) -> bool:
    """Whether `launcher` is hydra-submitit-launcher's (local or SLURM)."""
    from hydra_plugins.hydra_submitit_launcher.submitit_launcher import (  # type: ignore[import-untyped]
        BaseSubmititLauncher,
    )

    return isinstance(launcher, BaseSubmititLauncher)


@contextlib.contextmanager
def _outside_the_drivers_job() -> Iterator[None]:
    """Submit as if from a login node when the driver itself runs in a SLURM job.

    A job inherits the submitting job's SLURM_* variables (CPUs, memory, task counts), which
    make its `srun` fail or mis-size; submitit's `clean_env` hides them during submission.
    SLURM_CONF names the cluster itself, not the job, so it stays.
    """
    from submitit.helpers import clean_env

    cluster_conf = os.environ.get("SLURM_CONF")
    with clean_env():  # on exit it restores every variable it hid, SLURM_CONF included
        if cluster_conf is not None:
            os.environ["SLURM_CONF"] = cluster_conf
        yield


def _uncompleted_error(err: Exception) -> str:
    """One line for a job that left no result.

    submitit's header (the job and its scheduler state, say TIMEOUT or CANCELLED) and the last
    line of its error stream, the one that usually says why.
    """
    text = str(err).strip()
    if not text:
        return type(err).__name__
    header, _, stream = text.partition("Error stream produced:")
    reason = [line.strip() for line in stream.splitlines() if line.strip().strip("-")]
    words = " ".join(line.strip() for line in header.splitlines() if line.strip())
    return f"{type(err).__name__}: {words}" + (f"; last error line: {reason[-1]}" if reason else "")


class SubmititBackend:
    """Keeps jobs in flight through submitit and reports each as it finishes."""

    def __init__(
        self,
        launcher: Any,
        n_values: int,
        fixed: Sequence[str] = (),
        pack_function: str | None = None,
    ) -> None:
        import submitit
        from hydra_plugins.hydra_submitit_launcher.config import (  # type: ignore[import-untyped]
            BaseQueueConf,
        )

        self.launcher = launcher
        self.kind = launcher._EXECUTOR  # "local" or "slurm": never guessed from `sbatch` on PATH
        # SLURM jobs survive their driver and are re-attached; local ones are its children
        self.jobs_outlive_driver = self.kind == "slurm"
        self.n_values = n_values
        self.fixed = set(fixed)  # left out of the launch lines (every job has them)
        params = dict(launcher.params)
        self.folder = str(params["submitit_folder"])
        init: dict[str, Any] = {"folder": self.folder}
        # a timed-out training is not checkpointed: a requeue would only train it again from
        # scratch (submitit's local executor requeues 3 times unless told otherwise)
        init[f"{self.kind}_max_num_timeout"] = params.get("max_num_timeout", 0)
        self.executor = submitit.AutoExecutor(cluster=self.kind, **init)
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        self.executor.update_parameters(
            **{
                (k if k in base else f"{self.kind}_{k}"): v
                for k, v in params.items()
                if k not in _INIT_KEYS
            }
        )
        self.jobs: dict[str, Any] = {}
        self.pack_function = pack_function
        self.members: dict[str, list[str]] = {}  # a packed job in flight -> its members' ids

    def submit(self, overrides: list[str], job_num: int) -> str:
        """Submit one Hydra job; returns its scheduler job id."""
        with _outside_the_drivers_job():
            job = self.executor.submit(
                self.launcher,
                overrides,
                "hydra.sweep.dir",
                job_num,
                f"job_id_for_{job_num}",
                Singleton.get_state(),
            )
        self.jobs[str(job.job_id)] = job
        own = [o for o in overrides if o not in self.fixed]  # the full command is in the journal
        log.info("\t#%d (%s job %s): %s", job_num, self.kind, job.job_id, " ".join(own))
        return str(job.job_id)

    def submit_pack(self, members: Sequence[Launch]) -> tuple[str, list[str]]:
        """Submit one packed job (`_pack.PackJob`); returns its id and its members' ids."""
        assert self.pack_function is not None, "a pack needs the task's pack function"
        with _outside_the_drivers_job():
            job = self.executor.submit(
                PackJob(self.launcher, self.pack_function), list(members), Singleton.get_state()
            )
        pack = str(job.job_id)
        self.jobs[pack] = job
        self.members[pack] = [member_id(pack, m) for m in range(len(members))]
        numbers = ", ".join(f"#{num}" for _, num in members)
        log.info("\t%s (%s job %s): %d runs packed", numbers, self.kind, pack, len(members))
        return pack, list(self.members[pack])

    def poll(self) -> list[tuple[str, Outcome]]:
        """Jobs finished since the last poll, with their outcomes (failures included)."""
        from submitit.core.utils import UncompletedJobError

        finished = []
        for job_id, job in list(self.jobs.items()):
            if not job.done():
                continue
            del self.jobs[job_id]
            members = self.members.pop(job_id, None)
            try:
                job_return: Any = job.result()
            except UncompletedJobError as err:  # killed, timed out, cancelled, crashed
                if self.kind == "local":  # a controller killed alone leaves its tasks running
                    stop_tasks_of(job_id)
                finished += failed_job(job_id, members, _uncompleted_error(err))
                continue
            finished += job_outcomes(job_id, members, job_return, self.n_values)
        return finished

    def cancel(self, job_id: str) -> None:
        """Cancel a job in flight (a packed job with its first member cancelled)."""
        job_id = pack_of(job_id)[0]
        job = self.jobs.pop(job_id, None)
        self.members.pop(job_id, None)
        if job is None:
            return
        if self.kind == "local":
            stop_local_job(int(job_id), grace_s=10.0)
        job.cancel(check=False)  # no-op when stopped; SLURM: scancel

    def attach(self, job_id: str) -> bool:
        """Re-attach a job of an earlier driver (resume); False when it must be resubmitted.

        A packed job's member re-attaches its job (once, for all its members).
        """
        import submitit

        scheduler_id, index = pack_of(job_id)
        if scheduler_id not in self.jobs:
            if self.kind == "slurm":
                job: Any = submitit.SlurmJob(folder=self.folder, job_id=scheduler_id)
            else:
                job = submitit.LocalJob(folder=self.folder, job_id=scheduler_id)
                if not job.paths.result_pickle.exists():  # still running: never run it twice
                    stop_orphan(scheduler_id)  # (it finished while no driver watched: kept)
                    return False
            self.jobs[scheduler_id] = job
        if index is not None:
            self.members.setdefault(scheduler_id, []).append(job_id)
        return True

    def close(self) -> None:
        """Nothing to release: each job is its own process (or the scheduler's)."""


def _index(member: str) -> int:
    """A packed job's member's index in the job's returns."""
    index = pack_of(member)[1]
    assert index is not None, f"{member} is no member of a packed job"
    return index


class LauncherBackend:
    """Batches through any Hydra launcher (basic included): each batch waits for its slowest job.

    Submits are queued; `poll` launches the queue (consecutive job numbers in one launcher
    call) and returns every outcome.
    """

    jobs_outlive_driver = False  # in-process or the launcher's own batch: they end with us

    def __init__(self, launcher: Launcher, n_values: int, pack_function: str | None = None) -> None:
        self.launcher = launcher
        self.n_values = n_values
        self.queue: dict[str, tuple[list[str], int]] = {}
        self.pack_function = pack_function
        self.packs: dict[str, list[Launch]] = {}  # queued packed jobs, run in-process

    def submit_pack(self, members: Sequence[Launch]) -> tuple[str, list[str]]:
        """Queue one packed job for the next batch: it runs in this process (`PackJob`)."""
        pack = f"batch_pack_{members[0][1]}"
        self.packs[pack] = list(members)
        return pack, [member_id(pack, m) for m in range(len(members))]

    def submit(self, overrides: list[str], job_num: int) -> str:
        """Queue one job for the next batch."""
        job_id = f"batch_{job_num}"
        self.queue[job_id] = (overrides, job_num)
        return job_id

    def poll(self) -> list[tuple[str, Outcome]]:
        """Run the queued jobs, in job-number order."""
        jobs = sorted(self.queue.items(), key=lambda item: item[1][1])
        self.queue.clear()
        finished: list[tuple[str, Outcome]] = []
        start = 0
        while start < len(jobs):
            end = start + 1
            while end < len(jobs) and jobs[end][1][1] == jobs[end - 1][1][1] + 1:
                end += 1
            returns = self.launcher.launch(
                [overrides for _, (overrides, _) in jobs[start:end]],
                initial_job_idx=jobs[start][1][1],
            )
            finished += [
                (job_id, outcome_from_return(r, self.n_values))
                for (job_id, _), r in zip(jobs[start:end], returns, strict=True)
            ]
            start = end
        packs = sorted(self.packs.items(), key=lambda item: item[1][0][1])
        self.packs.clear()
        for pack, members in packs:
            assert self.pack_function is not None, "a pack needs the task's pack function"
            returns = PackJob(self.launcher, self.pack_function)(members)
            # the members' job logging was set up in this process: the driver's again, as
            # Hydra's basic launcher does after each job
            config: Any = getattr(self.launcher, "config")  # noqa: B009 - set by `setup`
            configure_log(config.hydra.hydra_logging, config.hydra.verbose)
            ids = [member_id(pack, m) for m in range(len(members))]
            finished += job_outcomes(pack, ids, returns, self.n_values)
        return finished

    def cancel(self, job_id: str) -> None:
        """Drop a queued job (a launched batch finishes before control returns)."""
        self.queue.pop(job_id, None)
        self.packs.pop(pack_of(job_id)[0], None)

    def attach(self, job_id: str) -> bool:
        """Batch jobs never outlive their driver: always resubmit."""
        return False

    def close(self) -> None:
        """Nothing to release: the launcher's jobs ended within each `poll`."""
