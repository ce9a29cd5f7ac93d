"""Public file helpers of the sweeper: atomic writes and the one-driver-per-folder lock.

Also used by the campaign and the landscape callback. The code lives in `_files.py`: Hydra's
plugin scan re-executes every public module of a plugin package in place, which would make
new exception classes here that no earlier `except` clause knows.
"""

from hydra_plugins.hpo_rs_sweeper._files import (
    DiskFullError,
    HeldLock,
    LockLostError,
    SweepLockedError,
    finite_or_none,
    naming_a_full_disk,
    sweep_lock,
    write_atomic,
)

__all__ = [
    "DiskFullError",
    "HeldLock",
    "LockLostError",
    "SweepLockedError",
    "finite_or_none",
    "naming_a_full_disk",
    "sweep_lock",
    "write_atomic",
]
