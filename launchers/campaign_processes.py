"""The processes a campaign runs: its children, stopped together, and SLURM arrays left running.

`launchers.campaign` starts every sweep driver and training through `Children`; a restarted
driver waits for the arrays a stopped one left queued (`wait_for_arrays_left_running`) rather
than submit them twice.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from launchers.campaign_plan import ROOT

log = logging.getLogger("campaign")


class Children:
    """The campaign's running subprocesses (sweep drivers, trainings), to stop them together.

    A SIGINT or SIGTERM to the campaign is passed on as SIGTERM: each sweep driver then
    journals a stop and cancels its local jobs, so a rerun resumes every sweep. Each child
    also gets SIGTERM when the campaign dies without passing anything on (kill -9:
    `launchers/parent_death.py`), so none runs on as an orphan beside a restart.
    """

    def __init__(self) -> None:
        self.running: set[subprocess.Popen[str]] = set()
        self.stopping: str | None = None
        self.lock = threading.Lock()

    def run(self, command: list[str], log_path: Path) -> int:
        """Run `command` with its output appended to `log_path`; its exit status."""
        log_path.parent.mkdir(parents=True, exist_ok=True)
        env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
        with log_path.open("a") as handle:  # a restart appends: the earlier run's end stays
            handle.write(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(command)}\n")
            handle.flush()
            with self.lock:
                if self.stopping:
                    return -signal.SIGTERM
                proc = subprocess.Popen(
                    [sys.executable, "-m", "launchers.parent_death", str(os.getpid()), *command],
                    cwd=ROOT,
                    stdout=handle,
                    stderr=subprocess.STDOUT,
                    text=True,
                    env=env,
                )
                self.running.add(proc)
            try:
                return proc.wait()
            finally:
                with self.lock:
                    self.running.discard(proc)

    def stop(self, signum: int, frame: Any) -> None:
        """Signal handler: pass SIGTERM on to every child; start nothing more."""
        name = signal.Signals(signum).name
        with self.lock:
            self.stopping = name
            children = list(self.running)
        log.warning("%s: stopping %d running sweep(s) and training(s)", name, len(children))
        for proc in children:
            proc.send_signal(signal.SIGTERM)


ARRAY_POLL_S = 10.0  # how often a re-attached array is looked at


def wait_for_arrays_left_running(group_dir: Path) -> bool:
    """Wait for SLURM arrays of this folder that a stopped driver left queued or running.

    Their ids are the folder names submitit keeps beside the trainings
    (`.submitit/<array>_<task>`); `squeue` says which are still alive. Submitting the array
    again instead would train each seed twice into the same folder. True if there was one.
    """
    ids = sorted({p.name.split("_")[0] for p in (group_dir / ".submitit").glob("[0-9]*_[0-9]*")})
    waited = False
    while shutil.which("squeue") and (alive := [i for i in ids if _queued(i)]):
        waited, ids = True, alive
        time.sleep(ARRAY_POLL_S)
    return waited


def _queued(job_id: str) -> bool:
    """Whether SLURM still has the job queued or running (an unknown id is long gone)."""
    listed = subprocess.run(
        ["squeue", "--noheader", "--format=%i", f"--jobs={job_id}"],
        capture_output=True,
        text=True,
        check=False,
    )
    return listed.returncode == 0 and bool(listed.stdout.strip())


def tail(path: Path, n: int = 20) -> str:
    """The last `n` lines of a log (empty when it is not there)."""
    return "\n".join(path.read_text(errors="replace").splitlines()[-n:]) if path.is_file() else ""
