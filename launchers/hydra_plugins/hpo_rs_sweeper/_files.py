"""File helpers of the sweeper (public through `files.py`): atomic writes, the folder lock.

Also used by the campaign and the landscape callback, so results everywhere are written the
same way (a reader never sees half a file; permissions follow the umask as with `open`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import math
import os
import socket
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


def finite_or_none(value: Any) -> Any:
    """`value` with every non-finite float (inf, NaN) as None, recursively: strict JSON.

    `json.dumps` writes them as `Infinity`/`NaN`, which no standard JSON reader accepts.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


class SweepLockedError(RuntimeError):
    """Another live driver holds the folder; the message names it."""


class LockLostError(SweepLockedError):
    """The lock file was deleted or replaced under a live driver: another may now run."""


@dataclass(frozen=True)
class HeldLock:
    """The lock a driver holds; `verify` before each write that only the holder may make."""

    path: Path
    inode: tuple[int, int]  # (device, inode) of the file this driver has flock'ed
    folder_locked: bool  # the folder itself is locked: a deleted file lets nobody in

    def verify(self) -> None:
        """Raise LockLostError when the folder is unlocked and `path` is not our file."""
        if self.folder_locked:
            return
        try:
            stat = self.path.stat()
            same = (stat.st_dev, stat.st_ino) == self.inode
        except FileNotFoundError:
            same = False
        if not same:
            raise LockLostError(
                f"{self.path} was deleted or replaced while this driver (pid {os.getpid()}) "
                "held it, so a second driver may now work in the same folder; stopping before "
                "writing anything more. Stop any other driver of this folder, then resume; "
                "never delete the lock file of a live driver (a dead driver's is taken over "
                "by the next one anyway)"
            )


def _lock_folder(folder: Path) -> int | None:
    """An exclusive flock on the folder itself: it survives a deleted lock file.

    None where the file system refuses it (NFS emulates flock with POSIX locks, which a
    folder cannot take): there the lock file's inode check before every write stands alone.
    """
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise
    except OSError:
        os.close(fd)
        return None
    return fd


def _refused(folder: Path, path: Path) -> SweepLockedError:
    holder = path.read_text().strip() if path.is_file() else ""
    return SweepLockedError(
        f"{folder} is in use by another driver ({holder or 'one whose lock file was deleted'}); "
        "let it finish or stop it first (a killed driver's lock is taken over by the next one)"
    )


@contextlib.contextmanager
def sweep_lock(folder: Path, name: str = ".lock", lock_folder: bool = True) -> Iterator[HeldLock]:
    """One driver per folder: an exclusive `flock` on the folder and on `<folder>/<name>`.

    The file names the holder in one line, `pid <pid> on <host> since <date> <time>`
    (readers of a sweep's files, say `python -m analysis optuna --follow`, read it; emptied
    when the driver ends). The kernel releases the locks when their
    process dies however it dies, so a lock left by a killed or requeued driver is simply
    taken over; only a live holder refuses the newcomer. The folder's own lock keeps a
    second driver out even when someone deletes the file; where a folder cannot be locked,
    `HeldLock.verify` notices the deleted file. A folder has one folder lock: a second kind
    of driver in the same folder (the campaign's, around the sweep's) passes
    `lock_folder=False`.
    """
    path = folder / name
    folder.mkdir(parents=True, exist_ok=True)
    try:
        folder_fd = _lock_folder(folder) if lock_folder else None
    except BlockingIOError:
        raise _refused(folder, path) from None
    handle = path.open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        if folder_fd is not None:
            os.close(folder_fd)
        raise _refused(folder, path) from None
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
    stat = os.fstat(handle.fileno())
    try:
        yield HeldLock(path, (stat.st_dev, stat.st_ino), folder_fd is not None)
    finally:
        handle.truncate(0)
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()
        if folder_fd is not None:
            os.close(folder_fd)
