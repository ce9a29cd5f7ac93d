"""`make check-upstream`: has an upstream limit that forces one of our pins lifted?

A network check (PyPI's JSON API), not a test; `--index DIR` reads `DIR/<package>.json`
files of the same shape instead (the test of this script). Each watched pin is forced by an
upstream release that cannot take the newer thing; the facts printed (what the newest
release requires) come from the packages' own metadata, never from this file. Exit status:
0 when every blocker still holds, 1 when one may have lifted (revisit the files named),
2 when PyPI cannot be reached.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from packaging.requirements import Requirement
from packaging.version import Version

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


@dataclass(frozen=True)
class Blocker:
    """A pin held back by `package`'s releases up to `through`."""

    package: str  # the upstream whose release would lift it
    through: str  # its last release known to hold the pin back
    holds: str  # what it holds: the requirement names printed from its metadata
    why: str  # the upstream issue, for the reader
    revisit: str  # our files that move with the pin


WATCH = (
    Blocker(
        "brax", "0.14.2", "jax",
        "brax 0.14.2 calls jax.device_put_replicated, removed in jax 0.10 (google/brax#671): "
        "jax stays below 0.10",
        "pyproject.toml (brax extra), requirements.lock jax/jaxlib, docs/dependencies.md",
    ),
    Blocker(
        "robosuite", "1.5.2", "mujoco",
        "robosuite 1.5.x breaks at run time with mujoco >= 3.10 (ARISE-Initiative/robosuite#817; "
        "its metadata does not cap mujoco): mujoco stays at 3.9",
        "pyproject.toml (brax and robosuite extras), requirements.lock mujoco, hpo_rs/envs/wipe.py",
    ),
    Blocker(
        "robosuite", "1.5.2", "mink",
        "robosuite 1.5.2 requires mink 0.0.5, which requires numpy < 2: robosuite stays at 1.5.1",
        "pyproject.toml (robosuite extra), requirements.lock robosuite",
    ),
    Blocker(
        "hydra-core", "1.3.8", "omegaconf",
        "hydra 1.3.8 refuses overrides on both sides of an option (facebookresearch/hydra#3053, "
        "fixed on main by PR #3133): hpo_rs/command_line.py reorders them",
        "hpo_rs/command_line.py, pyproject.toml (hydra-core, omegaconf), requirements.lock",
    ),
    Blocker(
        "dehb", "0.1.2", "numpy",
        "dehb 0.1.2 requires numpy < 2: `make bench-dehb` runs it in its own venv",
        "tests/benchmarks/dehb_compare.py (the isolated venv)",
    ),
)  # fmt: skip


def pinned() -> dict[str, str]:
    """Package -> version, from requirements.lock."""
    pins = {}
    for line in LOCK.read_text().splitlines():
        match = re.match(r"^([A-Za-z0-9_.-]+)==([^\s;#]+)", line)
        if match:
            pins[match.group(1).lower()] = match.group(2)
    return pins


def release(package: str, index: Path | None) -> dict[str, Any]:
    """PyPI's JSON description of `package` (its `info` is the newest release)."""
    if index is not None:
        data: dict[str, Any] = json.loads((index / f"{package}.json").read_text())
        return data
    with urllib.request.urlopen(f"https://pypi.org/pypi/{package}/json", timeout=30) as reply:
        data = json.load(reply)
        return data


def requirements_on(data: dict, name: str) -> list[str]:
    """The newest release's requirements on `name`, as its metadata states them."""
    found = []
    for text in data["info"].get("requires_dist") or []:
        requirement = Requirement(text)
        if requirement.name.lower() == name.lower():
            found.append(str(requirement))
    return found


def main(argv: list[str] | None = None) -> int:
    """One line per blocker: pinned, newest, what it requires, and whether it may lift."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--index", type=Path, default=None, help="a folder of <pkg>.json files")
    args = parser.parse_args(argv)
    pins, lifted, unreachable = pinned(), 0, False
    cache: dict[str, dict[str, Any]] = {}
    for blocker in WATCH:
        try:
            data = cache.setdefault(blocker.package, release(blocker.package, args.index))
        except OSError as err:
            sys.stdout.write(f"{blocker.package}: cannot reach PyPI ({err})\n")
            unreachable = True
            continue
        newest = Version(data["info"]["version"])
        states = requirements_on(data, blocker.holds) or [f"nothing on {blocker.holds}"]
        facts = (
            f"{blocker.package} (ours {pins.get(blocker.package, 'not pinned')}, newest {newest}, "
            f"which requires {'; '.join(states)})"
        )
        if newest > Version(blocker.through):
            lifted += 1
            verdict = (
                f"{newest} is past {blocker.through}: the pin may move. Revisit: {blocker.revisit}"
            )
        else:
            verdict = f"still held: nothing past {blocker.through}"
        sys.stdout.write(f"{facts}: {verdict}. Why: {blocker.why}\n")
    if lifted:
        sys.stdout.write(f"{lifted} blocker(s) may have lifted: check them, move the pins\n")
        return 1
    return 2 if unreachable else 0


if __name__ == "__main__":
    raise SystemExit(main())
