"""`make check-upstream` on a local index: exit 0 while every blocker holds, 1 when one lifts.

The real check reads PyPI's JSON API; here the same JSON shape comes from files, so the test
needs no network and can make a blocker look lifted.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / ".ci" / "check_upstream.py"

TODAY = {
    "brax": ("0.14.2", ["jax>=0.4.6", "mujoco"]),
    "robosuite": ("1.5.2", ["mujoco>=3.3.0", "mink==0.0.5", "numpy>=1.13.3"]),
    "hydra-core": ("1.3.8", ["omegaconf<2.4,>=2.2"]),
    "dehb": ("0.1.2", ["numpy<2.0,>=1.18.2"]),
}


def _index(folder: Path, releases: dict[str, tuple[str, list[str]]]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for package, (version, requires) in releases.items():
        info = {"info": {"version": version, "requires_dist": requires}}
        (folder / f"{package}.json").write_text(json.dumps(info))
    return folder


def _check(index: Path):
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--index", str(index)],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_every_blocker_holding_exits_zero_with_the_metadatas_facts(tmp_path):
    out = _check(_index(tmp_path / "today", TODAY))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "robosuite (ours 1.5.1, newest 1.5.2, which requires mink==0.0.5)" in out.stdout
    assert "which requires mujoco>=3.3.0" in out.stdout  # as its metadata says: no cap
    assert out.stdout.count("still held") == 5


def test_a_lifted_blocker_exits_non_zero_naming_what_to_revisit(tmp_path):
    lifted = {**TODAY, "brax": ("0.15.0", ["jax>=0.10"])}
    out = _check(_index(tmp_path / "lifted", lifted))
    assert out.returncode == 1
    assert "brax (ours 0.14.2, newest 0.15.0, which requires jax>=0.10): 0.15.0 is past 0.14.2" in (
        out.stdout
    )
    assert "1 blocker(s) may have lifted" in out.stdout and out.stdout.count("still held") == 4
