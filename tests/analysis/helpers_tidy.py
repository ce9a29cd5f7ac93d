"""Small literal tidy tables for the analysis tests (imported by them, not a test module)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"


def tidy_rows(
    cells: dict[tuple[str, str], list[list[float]]],
    *,
    environment="lunar",
    algorithm="ppo",
    objective="single",
    direction="minimize",
    std=5.0,
) -> pd.DataFrame:
    """A tidy table: for each (hpo, rpo), a list of runs, each a list of per-training o_goal means."""
    rows = []
    for (hpo, rpo), runs in cells.items():
        for r, values in enumerate(runs, start=1):
            # the baseline has no runs: its "runs" are more trainings, each its own seed
            first = 11 + (r - 1) * len(values) if (hpo, rpo) == ("base", "base") else 11
            for e, value in enumerate(values, start=first):
                rows.append(
                    {
                        "environment": environment,
                        "algorithm": algorithm,
                        "objective": objective,
                        "hpo": hpo,
                        "rpo": rpo,
                        "direction": direction,
                        "optimisation_seed": pd.NA if (hpo, rpo) == ("base", "base") else r,
                        "evaluation_seed": e,
                        "o_goal_mean": value,
                        "o_goal_std": std,
                        "default_return_mean": -value,
                        "default_return_std": 2 * std,
                    }
                )
    return pd.DataFrame(rows)


def run_analysis(*args: str):
    """`python -m analysis ARGS` in a subprocess, as a user runs it (output captured)."""
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "analysis", *args], capture_output=True, text=True, timeout=600
    )
