"""Cell summaries: median over optimisation runs of each run's median over its trainings.

Baseline trainings do not depend on the objective, so each objective column's baseline cell
uses that column's base/base rows when present, else the other column's (the published data
lack PPO-Ant and SAC-Humanoid multi-objective baselines).
"""

from __future__ import annotations

import pandas as pd

from analysis.schema import CELL_KEYS, EXPERIMENT_ORDER

METRICS = {
    "o_goal": ("o_goal_mean", "o_goal_std"),
    "default_return": ("default_return_mean", "default_return_std"),
}
"""metric name -> (per-training mean column, per-training std column)."""


def with_baselines_per_objective(df: pd.DataFrame) -> pd.DataFrame:
    """Rows of every cell, with the baseline repeated into objective columns that lack one."""
    is_base = (df["hpo"] == "base") & (df["rpo"] == "base")
    parts = [df]
    # (sort: the rows' order; every reader sorts or works by value)
    for _, group in df.groupby(["environment", "algorithm"], sort=False):  # pragma: no mutate
        present = set(group.loc[is_base.loc[group.index], "objective"])
        if not present:
            continue
        donor = group[is_base.loc[group.index] & (group["objective"] == sorted(present)[-1])]
        for objective in sorted(set(group["objective"]) - present):
            parts.append(donor.assign(objective=objective))
    return df if len(parts) == 1 else pd.concat(parts, ignore_index=True)


def run_label(df: pd.DataFrame) -> pd.Series:
    """One label per optimisation run within a cell (the baseline is one run of trainings)."""
    # the baseline's label need only differ from every run number
    return df["optimisation_seed"].map(
        lambda seed: "baseline" if pd.isna(seed) else str(int(seed))  # pragma: no mutate
    )


def experiment_rank(hpo: str, rpo: str) -> int:
    """Position of (hpo, rpo) in the paper's row order."""
    return EXPERIMENT_ORDER.index((hpo, rpo))


def cv_percent(mean: pd.Series, std: pd.Series) -> pd.Series:
    """Each training's coefficient of variation over its episodes, 100 * std / |mean|."""
    return 100.0 * std / mean.abs().mask(mean == 0)  # a zero mean: no CV (NaN), not inf


def summarise_cells(df: pd.DataFrame, metric: str) -> pd.DataFrame:
    """One row per cell with n_runs, n_evaluations, median, median_std and median_cv_percent.

    `median` is the median over runs of each run's median of the per-training mean;
    `median_std` the same of the per-training std (what the paper prints in parentheses and
    calls CV); `median_cv_percent` the same of the true per-training coefficient of variation,
    100 * std / |mean|.
    """
    mean_col, std_col = METRICS[metric]
    data = with_baselines_per_objective(df).assign(
        run=lambda d: run_label(d),
        cv=lambda d: cv_percent(d[mean_col], d[std_col]),
    )
    # sort=False here and below: the cells are sorted at the end (speed only)
    per_run = data.groupby([*CELL_KEYS, "run"], sort=False).agg(  # pragma: no mutate
        mean=(mean_col, "median"),
        std=(std_col, "median"),
        cv=("cv", "median"),
        n=(mean_col, "size"),
    )
    cells = per_run.groupby(level=CELL_KEYS, sort=False).agg(  # pragma: no mutate
        n_runs=("mean", "size"),
        n_evaluations=("n", "sum"),
        median=("mean", "median"),
        median_std=("std", "median"),
        median_cv_percent=("cv", "median"),
    )
    cells = cells.reset_index()
    cells["direction"] = cells["environment"].map(df.groupby("environment")["direction"].first())
    cells["rank"] = [experiment_rank(h, r) for h, r in zip(cells["hpo"], cells["rpo"], strict=True)]
    return cells.sort_values(["environment", "algorithm", "objective", "rank"]).reset_index(
        drop=True
    )
