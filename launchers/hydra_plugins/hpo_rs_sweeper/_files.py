"""File helpers of the sweeper (public through `files.py`): atomic writes, the folder lock.

Also used by the campaign and the landscape callback, so results everywhere are written the
same way (a reader never sees half a file; permissions follow the umask as with `open`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

log = logging.getLogger(__name__)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class DiskFullError(OSError):
    """No space (or quota) left where a sweep writes; the message names the file."""


@contextlib.contextmanager
def naming_a_full_disk(path: Path, what: str) -> Iterator[None]:
    """Turn ENOSPC/EDQUOT while writing `path` into a DiskFullError that says what to do."""
    try:
        yield
    except OSError as err:
        if isinstance(err, DiskFullError) or err.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        raise DiskFullError(
            err.errno,
            f"no space left on the device of {path} while writing {what}; everything written "
            "before is intact (a line cut short is repaired on resume): free space, then "
            "continue with hydra.sweeper.resume=true",
        ) from err


def write_atomic(path: Path, text: str) -> None:
    """Replace `path` with `text` atomically (temporary file in the same folder, then rename).

    On a full disk the old file stays as it was and the error names the file.
    """
    with naming_a_full_disk(path, "it (the previous version is kept)"):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            os.fchmod(fd, 0o666 & ~_umask())  # as open() would: mkstemp's 0600 hides it
            with os.fdopen(fd, "w") as handle:
                handle.write(text)
                handle.flush()
                os.fsync(handle.fileno())
            Path(tmp).replace(path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


class SweepLockedError(RuntimeError):
    """Another live driver holds the folder; the message names it."""


@contextlib.contextmanager
def sweep_lock(folder: Path, name: str = ".lock") -> Iterator[None]:
    """One driver per folder: an exclusive `flock` on `<folder>/<name>` while it runs.

    The file names the holder (pid, host, start). The kernel releases the lock when its
    process dies however it dies, so a lock left by a killed or requeued driver is simply
    taken over; only a live holder refuses the newcomer.
    """
    path = folder / name
    folder.mkdir(parents=True, exist_ok=True)
    handle = path.open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "a driver that has not written its name yet"
        handle.close()
        raise SweepLockedError(
            f"{folder} is in use by another driver ({holder}); let it finish or stop it "
            "first (a killed driver's lock is taken over by the next one)"
        ) from None
    handle.seek(0)
    previous = handle.read().strip()
    if previous:
        log.info("taking over the lock of %s, whose driver is gone (%s)", folder, previous)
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
