"""The one atomic writer of hpo-rs: records, policies and anything a reader may open mid-write.

A reader sees the old file or the whole new one; the new one is fsync'd before the rename
(it survives the machine's crash) and gets the mode `open()` would give it (0666 less the
umask: `mkstemp`'s 0600 would hide a record from the rest of a group sharing a cluster).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside `path` to write (by anyone: SB3's `save`); renamed on success.

    `suffix`: for writers that append their own unless the name has it (SB3: `.zip`).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with tmp.open("rb+") as handle:
            os.fsync(handle.fileno())
        tmp.chmod(0o666 & ~_umask())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: Path, data: str | bytes) -> None:
    """Replace `path` with `data` atomically."""
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data)


def strict_json_value(value: Any, where: str = "", found: list[str] | None = None) -> Any:
    """`value` with every NaN or infinite float as None: strict JSON.

    `NaN` and `Infinity` are no JSON, and most readers refuse them; `found` collects where
    each one was.
    """
    if isinstance(value, float) and not math.isfinite(value):
        if found is not None:
            found.append(where or "<value>")
        return None
    if isinstance(value, dict):
        return {
            k: strict_json_value(v, f"{where}.{k}" if where else str(k), found)
            for k, v in value.items()
        }
    if isinstance(value, list | tuple):
        return [strict_json_value(v, f"{where}[{i}]", found) for i, v in enumerate(value)]
    return value
