"""The sweep's journal: typed, frozen events, one JSON line each, and the file that holds them.

Every change of a sweep's state is one of these events: the loop appends it, then applies it
(`SweepState.apply`); a resume applies each logged one. The JSON shape is the line format of
`sweeper_events.jsonl` (`type` names the kind; unknown keys of older lines are ignored).
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._files import naming_a_full_disk
from hydra_plugins.hpo_rs_sweeper._trials import Trial

log = logging.getLogger(__name__)

EVENTS = "sweeper_events.jsonl"
Seed = int | tuple[int, ...]  # one seed, or all of them in one job (seeds.mode=all)


def _frozen(value: Any) -> Any:
    """JSON lists as tuples (recursively), so decoded events are immutable like fresh ones."""
    return tuple(_frozen(v) for v in value) if isinstance(value, list) else value


@dataclass(frozen=True)
class _Event:
    kind: ClassVar[str]
    durable: ClassVar[bool] = False  # fsync'd: survives the machine's crash, not only ours

    def to_json(self) -> dict[str, Any]:
        """The journal line's object."""
        return {"type": self.kind, **{f.name: getattr(self, f.name) for f in fields(self)}}

    @classmethod
    def _decode(cls, data: dict[str, Any]) -> dict[str, Any]:
        return {f.name: _frozen(data[f.name]) for f in fields(cls) if f.name in data}


@dataclass(frozen=True)
class Header(_Event):
    """First line of a sweep: everything that decides its trials (a resume must match it)."""

    kind: ClassVar[str] = "header"
    durable: ClassVar[bool] = True
    sweep: dict[str, Any]
    time: float = 0.0

    @classmethod
    def _decode(cls, data: dict[str, Any]) -> dict[str, Any]:
        return {"sweep": data["sweep"], "time": data.get("time", 0.0)}


@dataclass(frozen=True)
class Ask(_Event):
    """A trial asked of the optimizer, its overrides, seeds and the budget it reserves."""

    kind: ClassVar[str] = "ask"
    trial: Trial
    overrides: tuple[str, ...]
    seeds: tuple[Seed, ...]
    reserved_steps: int
    time: float

    def to_json(self) -> dict[str, Any]:
        """The trial as a plain object."""
        return {**super().to_json(), "trial": asdict(self.trial)}

    @classmethod
    def _decode(cls, data: dict[str, Any]) -> dict[str, Any]:
        trial = {**data["trial"], "vector": tuple(data["trial"]["vector"])}
        return {**super()._decode(data), "trial": Trial(**trial)}


@dataclass(frozen=True)
class Intent(_Event):
    """A job number spent before its job exists, with the job's full command line."""

    kind: ClassVar[str] = "intent"
    durable: ClassVar[bool] = True
    job_num: int
    overrides: tuple[str, ...]
    time: float = 0.0


@dataclass(frozen=True)
class Submit(_Event):
    """A (trial, seed) run's attempt launched as a job (or as a member of a packed one)."""

    kind: ClassVar[str] = "submit"
    trial_id: int
    run: int
    job_id: str  # a packed job's member: its own id, `<pack>+<member index>`
    job_num: int
    attempt: int
    time: float
    pack: str | None = None  # the packed job it runs in (hydra.sweeper.pack); None: its own

    def to_json(self) -> dict[str, Any]:
        """The line's object (`pack` only where the run is a member of a packed job)."""
        data = super().to_json()
        if self.pack is None:
            del data["pack"]
        return data


@dataclass(frozen=True)
class Result(_Event):
    """A run's final outcome (after its retries); `errors` holds every attempt's error."""

    kind: ClassVar[str] = "result"
    trial_id: int
    run: int
    outcome: Outcome
    errors: tuple[str, ...]
    time: float

    def to_json(self) -> dict[str, Any]:
        """The outcome's fields inline (the established line format)."""
        line = super().to_json()
        del line["outcome"]
        return {**line, **asdict(self.outcome)}

    @classmethod
    def _decode(cls, data: dict[str, Any]) -> dict[str, Any]:
        outcome = Outcome(
            data["ok"],
            tuple(data["values"]),
            data["error"],
            data["job_dir"],
            data.get("retryable", True),
            data.get("env_steps"),  # absent in older journals: the nominal budget
        )
        return {**super()._decode(data), "outcome": outcome}


@dataclass(frozen=True)
class Reserve(_Event):
    """A failed attempt to be retried: its error, and the budget the retry spends again."""

    kind: ClassVar[str] = "reserve"
    trial_id: int
    steps: int
    time: float
    run: int | None = None  # None in journals older than the typed log
    error: str | None = None


@dataclass(frozen=True)
class Tell(_Event):
    """A trial's value told to the optimizer (durable: the outputs are derived from tells)."""

    kind: ClassVar[str] = "tell"
    durable: ClassVar[bool] = True
    trial_id: int
    status: str  # ok | failed | infeasible
    value: float | None  # raw, in the task's units (None: failed before any value was seen)
    fitness: float  # what the optimizer minimises
    seed_values: tuple[float, ...]
    errors: tuple[str, ...]
    time: float

    def to_json(self) -> dict[str, Any]:
        """An infinite fitness (a failure with no value to stand in) as null: strict JSON."""
        line = super().to_json()
        return {**line, "fitness": None if math.isinf(self.fitness) else self.fitness}

    @classmethod
    def _decode(cls, data: dict[str, Any]) -> dict[str, Any]:
        decoded = super()._decode(data)
        fitness = decoded["fitness"]
        return {**decoded, "fitness": math.inf if fitness is None else float(fitness)}


@dataclass(frozen=True)
class Cancel(_Event):
    """A trial withdrawn untold (a limit with on_exhaustion=cancel, or an abort)."""

    kind: ClassVar[str] = "cancel"
    trial_id: int
    time: float


@dataclass(frozen=True)
class Stop(_Event):
    """The driver stopped: at the end, or on a signal (`reason`)."""

    kind: ClassVar[str] = "stop"
    durable: ClassVar[bool] = True
    elapsed_s: float
    time: float
    reason: str | None = None


Event = Header | Ask | Intent | Submit | Result | Reserve | Tell | Cancel | Stop
KINDS: dict[str, type[Event]] = {
    cls.kind: cls for cls in (Header, Ask, Intent, Submit, Result, Reserve, Tell, Cancel, Stop)
}


def from_json(data: dict[str, Any]) -> Event:
    """The event of a journal line's object; KeyError or TypeError when it is not one."""
    cls = KINDS[data["type"]]
    return cls(**cls._decode(data))


class JournalError(ValueError):
    """The event log is damaged in a way a crash cannot explain; the message names the line."""


class Journal:
    """The append-only event log of a sweep.

    `guard` runs before every append (the driver's lock check: a driver whose lock was taken
    from it must not write another line).
    """

    def __init__(self, path: Path, guard: Callable[[], None] | None = None) -> None:
        self.path = path
        self.guard = guard
        path.parent.mkdir(parents=True, exist_ok=True)

    def append(self, event: Event) -> None:
        """Append one event, flushed to the OS at once: it survives the driver's kill -9.

        Durable kinds are also fsync'd, so they survive the machine's crash.
        """
        if self.guard is not None:
            self.guard()
        try:
            line = json.dumps(event.to_json(), allow_nan=False) + "\n"
        except ValueError as err:  # inf or NaN: checked before it gets here, so a bug
            raise ValueError(
                f"a {event.kind} event holds a number JSON cannot represent ({err}): {event}; "
                f"not written to {self.path}"
            ) from None
        with naming_a_full_disk(self.path, f"a {event.kind} event"), self.path.open("a") as handle:
            handle.write(line)
            handle.flush()
            if event.durable:
                os.fsync(handle.fileno())

    def header(self) -> Header | None:
        """The first line's header, without reading on; None: no journal, or a torn first line."""
        if not self.path.is_file():
            return None
        with self.path.open("rb") as handle:
            event = self._decode(handle.readline(), 1)
        return event if isinstance(event, Header) else None

    def read(self, repair: bool = False) -> list[Event]:
        """All complete events.

        A torn tail (a line cut short, undecodable or NUL-filled by a crash, and anything
        after it that is no better) is dropped with a warning naming the file and line; with
        `repair` the file is also truncated there, so the next append starts a clean line.
        A bad line followed by good ones is not a crash but damage: `JournalError`.
        """
        if not self.path.is_file():
            return []
        data = self.path.read_bytes()
        events: list[Event] = []
        good_end = 0  # byte offset just past the last good line
        first_bad: int | None = None
        offset = 0
        for number, line in enumerate(data.splitlines(keepends=True), start=1):
            event = self._decode(line, number)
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

    def _decode(self, line: bytes, number: int) -> Event | None:
        """One complete line as an event; None when torn or unreadable (a crash's doing)."""
        if not line.endswith(b"\n") or b"\x00" in line:
            return None
        try:
            data = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError):
            return None
        if not isinstance(data, dict) or "type" not in data:
            return None
        try:
            return from_json(data)
        except (KeyError, TypeError) as err:  # a whole line that is no event of ours
            raise JournalError(
                f"{self.path} line {number}: not a sweeper event ({type(err).__name__}: {err}); "
                "was it written by another version? Start a new sweep dir"
            ) from None
