"""Beyond the paper: IQM with stratified-bootstrap 95% intervals and probability of improvement.

rliable's estimators (Agarwal et al., 2021) implemented on our tidy table. rliable itself
installs beside numpy 2, but its `arch` dependency is capped below 8, and those versions crash
under pandas 3 (which this project pins), so it is not a dependency. Strata are optimisation
runs, so every bootstrap replicate keeps each run's trainings together in proportion.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.aggregate import run_label, with_baselines_per_objective
from analysis.render import render_plain
from analysis.schema import CELL_KEYS, EXPERIMENT_ORDER, OBJECTIVES, display
from analysis.stats import interquartile_mean, probability_of_improvement, stratified_resamples
from analysis.tables import environment_order

COMBINED = ("dehb", "dehb")


def iqm_table(df: pd.DataFrame, reps: int = 1000, seed: int = 0) -> pd.DataFrame:
    """Per cell: IQM of o_goal and the probability that dehb/dehb beats the cell.

    Both with stratified-bootstrap 95% intervals; `seed` makes them reproducible.
    """
    rows = with_baselines_per_objective(df).assign(run=lambda d: run_label(d))
    out = []
    for (env, algo, objective), column in rows.groupby(
        ["environment", "algorithm", "objective"], sort=True
    ):
        maximize = column["direction"].iloc[0] == "maximize"
        combined = column[(column["hpo"] == COMBINED[0]) & (column["rpo"] == COMBINED[1])]
        combined_strata = [g["o_goal_mean"].to_numpy() for _, g in combined.groupby("run")]
        for (hpo, rpo), cell in column.groupby(["hpo", "rpo"], sort=False):
            strata = [g["o_goal_mean"].to_numpy() for _, g in cell.groupby("run")]
            rng = np.random.default_rng(seed)
            boot = interquartile_mean(stratified_resamples(strata, reps, rng), axis=1)
            record = {
                "environment": env,
                "algorithm": algo,
                "objective": objective,
                "hpo": hpo,
                "rpo": rpo,
                "iqm": interquartile_mean(cell["o_goal_mean"]),
                "iqm_low": float(np.percentile(boot, 2.5)),
                "iqm_high": float(np.percentile(boot, 97.5)),
                "p_improvement": np.nan,
                "p_improvement_low": np.nan,
                "p_improvement_high": np.nan,
            }
            if combined_strata and (hpo, rpo) != COMBINED:
                record["p_improvement"] = probability_of_improvement(
                    combined["o_goal_mean"], cell["o_goal_mean"], maximize
                )
                draws = probability_of_improvement(
                    stratified_resamples(combined_strata, reps, rng),
                    stratified_resamples(strata, reps, rng),
                    maximize,
                )
                record["p_improvement_low"] = float(np.percentile(draws, 2.5))
                record["p_improvement_high"] = float(np.percentile(draws, 97.5))
            out.append(record)
    table = pd.DataFrame(
        out,
        columns=[
            *CELL_KEYS,
            "iqm",
            "iqm_low",
            "iqm_high",
            "p_improvement",
            "p_improvement_low",
            "p_improvement_high",
        ],
    )
    # a fixed row order: environments as the paper, then objectives, then experiments
    rank = {cell: i for i, cell in enumerate(EXPERIMENT_ORDER)}
    table["rank"] = [rank[(h, r)] for h, r in zip(table["hpo"], table["rpo"], strict=True)]
    table["objective_rank"] = table["objective"].map(OBJECTIVES.index)
    table = table.sort_values(
        ["environment", "algorithm", "objective_rank", "rank"], key=environment_order
    )
    return table.drop(columns=["rank", "objective_rank"]).reset_index(drop=True)


def render_iqm(table: pd.DataFrame, fmt: str) -> str:
    """The IQM table rounded alike: values to whole units, probabilities to 2 decimals."""
    shown = table.copy()
    for column in ("iqm", "iqm_low", "iqm_high"):
        shown[column] = shown[column].map(lambda v: f"{v:.0f}")
    for column in ("p_improvement", "p_improvement_low", "p_improvement_high"):
        shown[column] = shown[column].map(lambda v: "" if pd.isna(v) else f"{v:.2f}")
    for column in ("environment", "algorithm", "objective"):
        shown[column] = shown[column].map(display)
    return render_plain(shown, fmt)
