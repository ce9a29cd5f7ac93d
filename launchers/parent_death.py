"""Run a command that dies with the process that started it.

`python -m launchers.parent_death PARENT_PID COMMAND...`

The campaign driver starts sweep drivers and trainings; killed with kill -9, it could not pass
its stop on, and they ran on as orphans beside the trainings a restart starts again in the
same folders. Linux's parent-death signal (`prctl(PR_SET_PDEATHSIG)`, kept across `exec`)
sends them SIGTERM when their parent dies, however it dies: a sweep driver then journals a
stop and cancels its jobs, as it does on the campaign's own SIGTERM. The signal is set in
this small process, which then becomes the command (`exec`): `subprocess`'s `preexec_fn`
could set it too, but is unsafe in a driver that starts children from several threads.
Elsewhere (macOS) the command runs without it.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def main(argv: list[str]) -> None:
    """Arm the parent-death signal, check the parent still lives, become the command."""
    parent, command = int(argv[0]), argv[1:]
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
        if os.getppid() != parent:  # it died before the signal was armed
            raise SystemExit(128 + signal.SIGTERM)
    os.execvp(command[0], command)


if __name__ == "__main__":
    main(sys.argv[1:])
