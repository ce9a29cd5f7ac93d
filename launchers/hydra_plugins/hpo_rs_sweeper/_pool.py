"""Warm workers: the sweep's jobs run in long-lived local processes, one per worker.

`hydra.sweeper.warm_workers=true`. A fresh process a job pays for an interpreter, the
task's imports and, for a JAX task, every program it compiles, again each job; a warm
worker pays once and keeps them, so a later job of the same program starts training at
once. A job is the same callable as anywhere (`_pack.OneJob` or `_pack.PackJob`: Hydra's
`run_job`), so its folder, `.hydra/` files, log and return are those of any job.

Workers are the driver's children and never outlive it: each watches its parent and exits
when it dies, so a driver killed with -9 leaves nothing training, and its jobs in flight run
again on resume. A worker that dies (a crash, the OOM killer) or overruns the launcher's
`timeout_min` fails its job with a word saying so, and a fresh worker takes its place.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import cloudpickle  # type: ignore[import-untyped]  # submitit's own dependency
from hydra.core.singleton import Singleton
from hydra_plugins.hpo_rs_sweeper._backends import Outcome, failed_job, job_outcomes
from hydra_plugins.hpo_rs_sweeper._pack import Launch, OneJob, PackJob, member_id, pack_of

log = logging.getLogger(__name__)

WARM_FOLDER = ".warm"  # in the sweep dir: each worker's output, worker_<i>.log
PARENT_CHECK_S = 0.5  # how often a worker looks whether its driver is still alive


def serve(conn: Connection, log_path: str, parent: int) -> None:
    """A worker's life: run each job it receives, send back its return, until told to stop.

    Its output (the jobs' console logs, the libraries' own lines) goes to `log_path`; each
    job's own log is in its folder as with any launcher. Ctrl-C reaches the driver's whole
    process group: a worker ignores it, as the driver stops its jobs itself.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    with Path(log_path).open("ab", buffering=0) as out:
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
    threading.Thread(target=_exit_with, args=(parent,), daemon=True).start()
    while True:
        try:
            payload = conn.recv_bytes()
        except EOFError:  # the driver closed its end: the sweep is over
            return
        job, args = cloudpickle.loads(payload)
        try:
            reply: tuple[str, Any] = ("return", job(*args))
        except BaseException as err:  # noqa: BLE001 - the job's own failure, sent back as one
            reply = ("error", f"{type(err).__name__}: {err}")
        try:
            data = cloudpickle.dumps(reply)
        except Exception as err:  # noqa: BLE001 - a return that cannot travel fails its job
            data = cloudpickle.dumps(("error", f"the job's return cannot be sent back: {err}"))
        conn.send_bytes(data)


def _exit_with(parent: int) -> None:
    """Exit as soon as the driver that started this worker is gone (killed, even with -9)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


@dataclass
class _Worker:
    """One long-lived process and its end of the pipe; `job` is what it runs now."""

    process: Any  # multiprocessing's SpawnProcess
    conn: Connection
    job: str | None = None
    deadline: float | None = None


@dataclass
class _Job:
    """A job waiting for or held by a worker: its id, its callable's pickle, its members."""

    job_id: str
    payload: bytes
    members: list[str] | None = None  # a packed job's members' ids
    words: str = ""  # what the driver's log says of it


class WarmBackend:
    """Keeps the sweep's jobs in flight in `n_workers` long-lived local processes."""

    jobs_outlive_driver = False  # the workers die with their driver: jobs run again on resume

    def __init__(
        self,
        launcher: Any,
        n_values: int,
        n_workers: int,
        folder: Path,
        timeout_s: float | None = None,
        fixed: Sequence[str] = (),
        pack_function: str | None = None,
    ) -> None:
        self.launcher = launcher
        self.n_values = n_values
        self.folder = folder
        self.timeout_s = timeout_s
        self.fixed = set(fixed)
        self.pack_function = pack_function
        self.context = multiprocessing.get_context("spawn")  # no fork of a threaded driver
        self.folder.mkdir(parents=True, exist_ok=True)
        self.workers = [self._start(i) for i in range(n_workers)]
        self.waiting: deque[_Job] = deque()
        self.running: dict[str, tuple[_Job, _Worker]] = {}
        self.count = 0

    def _start(self, index: int) -> _Worker:
        ours, theirs = self.context.Pipe()
        log_path = self.folder / f"worker_{index}.log"
        process = self.context.Process(
            target=serve, args=(theirs, str(log_path), os.getpid()), name=f"hpo-rs-worker-{index}"
        )
        process.start()
        theirs.close()
        return _Worker(process, ours)

    def _job_id(self) -> str:
        """A job id no other driver of this sweep gave (the driver's pid and a count)."""
        self.count += 1
        return f"warm{os.getpid()}-{self.count}"

    def _payload(self, job: Any, *args: Any) -> bytes:
        data: bytes = cloudpickle.dumps((job, (*args, Singleton.get_state())))
        return data

    def submit(self, overrides: list[str], job_num: int) -> str:
        """Queue one Hydra job for the next free worker; returns its id."""
        job_id = self._job_id()
        own = " ".join(o for o in overrides if o not in self.fixed)
        words = f"#{job_num} (warm job {job_id}): {own}"
        self.waiting.append(
            _Job(job_id, self._payload(OneJob(self.launcher), overrides, job_num), words=words)
        )
        self._dispatch()
        return job_id

    def submit_pack(self, members: Sequence[Launch]) -> tuple[str, list[str]]:
        """Queue one packed job (`_pack.PackJob`); returns its id and its members' ids."""
        assert self.pack_function is not None, "a pack needs the task's pack function"
        pack = self._job_id()
        ids = [member_id(pack, m) for m in range(len(members))]
        numbers = ", ".join(f"#{num}" for _, num in members)
        job = PackJob(self.launcher, self.pack_function)
        self.waiting.append(
            _Job(
                pack,
                self._payload(job, list(members)),
                ids,
                f"{numbers} (warm job {pack}): {len(members)} runs packed",
            )
        )
        self._dispatch()
        return pack, ids

    def _dispatch(self) -> None:
        """Hand waiting jobs to idle workers (a dead idle worker replaced first)."""
        for index, worker in enumerate(self.workers):
            if not self.waiting:
                return
            if worker.job is not None:
                continue
            if not worker.process.is_alive():
                worker = self.workers[index] = self._start(index)
            job = self.waiting.popleft()
            worker.conn.send_bytes(job.payload)
            worker.job = job.job_id
            worker.deadline = None if self.timeout_s is None else time.monotonic() + self.timeout_s
            self.running[job.job_id] = (job, worker)
            log.info("\t%s", job.words)

    def poll(self) -> list[tuple[str, Outcome]]:
        """Jobs finished since the last poll, with their outcomes (failures included)."""
        finished: list[tuple[str, Outcome]] = []
        for job_id, (job, worker) in list(self.running.items()):
            if worker.conn.poll():
                try:
                    kind, value = cloudpickle.loads(worker.conn.recv_bytes())
                except (EOFError, OSError) as err:  # died while sending
                    kind, value = "error", self._death(worker, err)
                self._release(job_id, worker)
                finished += self._outcomes(job, kind, value)
            elif not worker.process.is_alive():
                self._release(job_id, worker)
                finished += self._outcomes(job, "error", self._death(worker, None))
            elif worker.deadline is not None and time.monotonic() > worker.deadline:
                self._stop(worker)
                self._release(job_id, worker)
                minutes = (self.timeout_s or 0) / 60
                words = f"timed out: ran past the launcher's timeout_min ({minutes:g} min)"
                finished += self._outcomes(job, "error", words)
        self._dispatch()
        return finished

    def _release(self, job_id: str, worker: _Worker) -> None:
        self.running.pop(job_id, None)
        worker.job, worker.deadline = None, None

    def _death(self, worker: _Worker, err: BaseException | None) -> str:
        worker.process.join(timeout=5)
        code = worker.process.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        return (
            f"the warm worker running this job died ({how}"
            + (f"; {type(err).__name__}: {err}" if err is not None else "")
            + f"); its output: {self.folder}; a fresh worker runs the next job"
        )

    def _outcomes(self, job: _Job, kind: str, value: Any) -> list[tuple[str, Outcome]]:
        if kind == "error":
            return failed_job(job.job_id, job.members, str(value))
        return job_outcomes(job.job_id, job.members, value, self.n_values)

    def _stop(self, worker: _Worker, grace_s: float = 10.0) -> None:
        """End a worker's process (its job with it): SIGTERM, then SIGKILL after `grace_s`."""
        worker.process.terminate()
        worker.process.join(timeout=grace_s)
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join(timeout=grace_s)
        worker.conn.close()

    def cancel(self, job_id: str) -> None:
        """Cancel a job: dropped while it waits, its worker stopped (and replaced) if running."""
        job_id = pack_of(job_id)[0]
        self.waiting = deque(j for j in self.waiting if j.job_id != job_id)
        held = self.running.get(job_id)
        if held is not None:
            self._stop(held[1])
            self._release(job_id, held[1])

    def attach(self, job_id: str) -> bool:
        """A warm job dies with its driver: always run it again."""
        return False

    def close(self) -> None:
        """End every worker: told by closing its pipe, stopped if it does not exit."""
        for worker in self.workers:
            with contextlib.suppress(OSError):
                worker.conn.close()
        deadline = time.monotonic() + 10
        for worker in self.workers:
            worker.process.join(timeout=max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=5)
