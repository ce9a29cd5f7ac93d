"""`make bench` (campaign part): sweeps side by side against the same campaign one at a time.

What it measures: the campaign driver's scheduling of real sweeps of real (tiny) trainings.
The smoke preset at a tiny budget (LunarLander SAC, random search over hyperparameters, 2
trials per sweep, 3 optimisation runs, 1 evaluation seed) runs twice into fresh folders:
`max_sweeps=1` (the old driver: one sweep after another) and `max_sweeps=0` (every sweep
side by side within the cores). Both are scored by their wall time; the ratio is printed.
Goal: side by side faster than one at a time (ratio > 1) on 2 cores.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "smoke"))
from helpers_campaign import TINY  # noqa: E402  (the campaign tests' miniature)

BENCH = [*TINY, "experiments=[dehb/base]", "optimisation_seeds=[1,2,3]", "evaluation_seeds=[11]"]


def wall_time(max_sweeps: int) -> float:
    """One campaign's wall time in seconds, into a fresh folder."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "launchers.campaign", "--preset", "smoke", "--out", out]
        start = time.perf_counter()
        done = subprocess.run(
            [*command, *BENCH, f"max_sweeps={max_sweeps}"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"campaign failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return elapsed


def main() -> None:
    one_at_a_time = wall_time(1)
    side_by_side = wall_time(0)
    ratio = one_at_a_time / side_by_side
    print(
        f"campaign: 3 sweeps one at a time {one_at_a_time:.0f} s, side by side "
        f"{side_by_side:.0f} s: {ratio:.2f}x (goal > 1)"
    )


if __name__ == "__main__":
    main()
