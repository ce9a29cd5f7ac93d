"""`make check-upstream`: have the packages that hold our pins back released past them?

A network check (PyPI's JSON API), not a test. Each pin below is forced by an upstream
limit; when that upstream moves, the pin and the README facts named here can move too.
It only reports.
"""

from __future__ import annotations

import json
import re
import sys
import urllib.request
from pathlib import Path

from packaging.version import Version

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"

# package -> (the last release known to hold a pin back, why, what to revisit past it)
WATCH = {
    "brax": (
        "0.14.2",
        "jax stays at 0.9.2 until a brax release after 0.14.2 (the fix for jax >= 0.10 is on "
        "brax's main branch since 2026-03-25)",
        "docs/dependencies.md (the jax pin), requirements.lock jax/jaxlib, tests/gpu",
    ),
    "robosuite": (
        "1.5.2",
        "robosuite 1.5.1 because 1.5.2 forces numpy < 2; robosuite caps mujoco below 3.10, "
        "which holds mujoco at 3.9",
        "docs/dependencies.md (the robosuite and mujoco pins), hpo_rs/envs/wipe.py",
    ),
}


def pinned() -> dict[str, str]:
    """Package -> version, from requirements.lock."""
    pins = {}
    for line in LOCK.read_text().splitlines():
        match = re.match(r"^([A-Za-z0-9_.-]+)==([^\s;#]+)", line)
        if match:
            pins[match.group(1).lower()] = match.group(2)
    return pins


def latest(package: str) -> tuple[Version, list[str]]:
    """The newest final release on PyPI and what it requires."""
    with urllib.request.urlopen(f"https://pypi.org/pypi/{package}/json", timeout=30) as reply:
        data = json.load(reply)
    # `info` describes the newest release
    return Version(data["info"]["version"]), data["info"].get("requires_dist") or []


def main() -> None:
    """One line per watched package: pinned, latest, its limits, and whether a pin can move."""
    pins = pinned()
    for package, (blocker, why, revisit) in WATCH.items():
        try:
            newest, requires = latest(package)
        except OSError as err:
            sys.stdout.write(f"{package}: cannot reach PyPI ({err}); pinned {pins[package]}\n")
            continue
        limits = [r for r in requires if re.match(r"(numpy|mujoco|jax)\b", r)]
        if newest > Version(blocker):
            verdict = f"{newest} is past {blocker}: the pin may move. Revisit: {revisit}"
        else:
            verdict = f"nothing past {blocker} yet"
        sys.stdout.write(
            f"{package} (pinned {pins[package]}, latest {newest}, which requires "
            f"{'; '.join(limits) or 'none of numpy/mujoco/jax'}): {verdict}. Why: {why}\n"
        )


if __name__ == "__main__":
    main()
