"""Stopping submitit-local jobs from outside: their controllers and task processes.

A local job is a controller process (its pid is the job id) whose tasks run the training.
These helpers find them through /proc, so a driver can stop a job quietly, one left by a
killed driver, or the tasks a dead controller left behind.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import time
from pathlib import Path

log = logging.getLogger(__name__)


def stop_orphan(job_id: str, grace_s: float = 30.0) -> None:
    """Stop a local job whose driver died (its pid is its submitit controller's)."""
    pid = int(job_id)
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return  # gone (or not ours to see)
    if b"submitit" not in cmdline:
        return  # the pid was reused by something else
    log.warning("stopping local job %s, left running by a killed driver", job_id)
    stop_local_job(pid, grace_s)


def stop_local_job(pid: int, grace_s: float) -> None:
    """Stop a submitit-local job quietly, escalating after `grace_s` each time.

    SIGINT to its tasks, so its controller sees them end and exits by itself; only if it
    does not, SIGINT to the controller (what `LocalJob.cancel` does: it then prints a
    KeyboardInterrupt traceback into the driver's terminal), then SIGKILL.
    """
    for signum in (None, signal.SIGINT, signal.SIGKILL):
        targets = _children(pid) if signum is None else [pid]
        for target in targets:
            with contextlib.suppress(ProcessLookupError):
                os.kill(target, signum or signal.SIGINT)
        deadline = time.time() + grace_s
        while time.time() < deadline and _running(pid):
            time.sleep(0.05)
        if not _running(pid):
            return


def stop_tasks_of(job_id: str, grace_s: float = 10.0) -> None:
    """Stop the task processes of a local job whose controller is gone.

    submitit gives each task `SUBMITIT_LOCAL_JOB_ID=<the controller's pid>`; with the
    controller dead (killed on its own, or by the OOM killer) they are orphans that would
    train on beside the job's retry and past the sweep's end.
    """
    marker = f"SUBMITIT_LOCAL_JOB_ID={job_id}".encode()
    tasks = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker in environ.read_bytes().split(b"\0"):
                tasks.append(int(environ.parent.name))
        except OSError:  # gone, or not ours to read
            continue
    if tasks:
        log.warning(
            "stopping %d task(s) of local job %s, whose controller died", len(tasks), job_id
        )
    for signum in (signal.SIGINT, signal.SIGKILL):  # submitit's tasks take SIGTERM as a preemption
        for pid in tasks:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)
        deadline = time.time() + grace_s
        while time.time() < deadline and any(_running(pid) for pid in tasks):
            time.sleep(0.05)
        if not any(_running(pid) for pid in tasks):
            return


def _children(pid: int) -> list[int]:
    """The processes whose parent is `pid` (a controller's tasks)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(") ", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _running(pid: int) -> bool:
    return Path(f"/proc/{pid}").exists() and not _zombie(pid)


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1].startswith("Z")
    except (FileNotFoundError, IndexError):
        return True
