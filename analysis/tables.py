"""The paper's tables from the tidy evaluation table.

Task performance, default-shaped return and LME statistics, plus explicit vs implicit scaling
when the data have it (the best configurations: `analysis.configurations`).

Each table is a tidy DataFrame; `analysis.render` pivots it for reading (Markdown, LaTeX).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from analysis.aggregate import METRICS, run_label, summarise_cells, with_baselines_per_objective
from analysis.schema import (
    CELL_KEYS,
    OBJECTIVES,
    SCALINGS,
    environment_rank,
)
from analysis.stats import GROUPINGS, mixed_effects_test

SIGNIFICANCE = 0.05
PERFORMANCE_COLUMNS = [
    *CELL_KEYS,
    "n_runs",
    "n_evaluations",
    "median",
    "median_std",
    "median_cv_percent",
    "best",
    "p_value",
    "bold",
]
LME_COLUMNS = [
    "environment",
    "algorithm",
    "objective",
    "metric",
    "hpo",
    "rpo",
    "best_hpo",
    "best_rpo",
    "grouping",
    "p_value",
    "p_white",
    "p_shapiro",
    "n_outliers",
    "significant",
]


def metric_direction(metric: str, task_direction: str) -> str:
    """o_goal follows the task's direction; a return is always maximised."""
    return task_direction if metric == "o_goal" else "maximize"


def environment_order(column: pd.Series) -> pd.Series:
    """Sort key: the paper's environments in its order, then any other by name (stable)."""
    if column.name != "environment":
        return column
    return column.map(lambda name: f"{environment_rank(name):04d} {name}")


def best_cell(cells: pd.DataFrame, direction: str, decimals: int) -> int:
    """Index into `cells` of the best cell by rounded median; ties go by the paper's row order."""
    rounded = cells["median"].round(decimals)
    target = rounded.min() if direction == "minimize" else rounded.max()
    tied = cells[rounded == target]
    return int(tied.sort_values("rank").index[0])


def _check_grouping(grouping: str) -> None:
    if grouping not in GROUPINGS:
        raise ValueError(f"unknown grouping {grouping!r}; allowed: {', '.join(GROUPINGS)}")


def _groups(rows: pd.DataFrame, grouping: str, cell_label: str) -> list[str]:
    runs = run_label(rows)
    if grouping == "paper":  # the paper shares run labels 1..5 across the two experiments
        return list(runs)
    return [f"{cell_label}:{r}" for r in runs]


def column_tests(
    df: pd.DataFrame,
    metric: str,
    grouping: str,
    decimals: int = 0,
    baselines_compete: bool = False,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Performance rows and LME rows of `metric` for every (environment, algorithm, objective).

    The paper's rule: the best cell is the best optimisation experiment of the column, tested
    against each other optimisation experiment; the baseline (base/base) is shown but never
    best, bold or tested, unless `baselines_compete`.

    Raises:
        ValueError: for an unknown grouping.
    """
    _check_grouping(grouping)
    mean_col = METRICS[metric][0]
    rows = with_baselines_per_objective(df)
    cells = summarise_cells(rows, metric)  # idempotent on rows that already have their baselines
    perf_parts, lme_rows = [], []
    # (sort: `summarise_cells` gave the cells in order; `no mutate` spares that equivalence)
    for (env, algo, objective), column in cells.groupby(
        ["environment", "algorithm", "objective"],
        sort=False,  # pragma: no mutate
    ):
        direction = metric_direction(metric, str(column["direction"].iloc[0]))
        baseline = (column["hpo"] == "base") & (column["rpo"] == "base")
        competing = column if baselines_compete or baseline.all() else column[~baseline]
        best = best_cell(competing, direction, decimals)
        best_hpo, best_rpo = column.loc[best, "hpo"], column.loc[best, "rpo"]
        in_column = rows[
            (rows["environment"] == env)
            & (rows["algorithm"] == algo)
            & (rows["objective"] == objective)
        ]
        best_rows = in_column[(in_column["hpo"] == best_hpo) & (in_column["rpo"] == best_rpo)]
        column = column.assign(best=column.index == best, p_value=np.nan)
        for index, cell in competing.iterrows():
            if index == best:
                continue
            other = in_column[(in_column["hpo"] == cell["hpo"]) & (in_column["rpo"] == cell["rpo"])]
            test = mixed_effects_test(
                best_rows[mean_col],
                other[mean_col],
                # the two labels need only differ (runs of two cells are not one group)
                _groups(best_rows, grouping, "best"),  # pragma: no mutate
                _groups(other, grouping, "other"),  # pragma: no mutate
            )
            column.loc[index, "p_value"] = test.p_value
            lme_rows.append(
                {
                    "environment": env,
                    "algorithm": algo,
                    "objective": objective,
                    "metric": metric,
                    "hpo": cell["hpo"],
                    "rpo": cell["rpo"],
                    "best_hpo": best_hpo,
                    "best_rpo": best_rpo,
                    "grouping": grouping,
                    "p_value": test.p_value,
                    "p_white": test.p_white,
                    "p_shapiro": test.p_shapiro,
                    "n_outliers": test.n_outliers,
                    "significant": test.p_value < SIGNIFICANCE,
                }
            )
        column["bold"] = column["best"] | (column["p_value"] >= SIGNIFICANCE)  # NaN: not bold
        perf_parts.append(column)
    perf = pd.concat(perf_parts, ignore_index=True)  # pragma: no mutate (reset below)
    perf["objective"] = pd.Categorical(perf["objective"], OBJECTIVES)
    perf = perf.sort_values(
        ["environment", "algorithm", "objective", "rank"], key=environment_order
    )
    perf["objective"] = perf["objective"].astype(str)
    return perf[PERFORMANCE_COLUMNS].reset_index(drop=True), pd.DataFrame(
        lme_rows, columns=LME_COLUMNS
    )


def main_results(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the paper's main tables: explicit scaling where a row has a `scaling`.

    Implicit-scaling runs of Brax SAC are the same cells under another setting; they belong in
    Table 4 (`scaling_table`), not pooled into the main cells.
    """
    if "scaling" not in df.columns:
        return df
    return df[df["scaling"].isna() | (df["scaling"] == SCALINGS[0])]


def scaling_table(df: pd.DataFrame, grouping: str = "run") -> pd.DataFrame | None:
    """Table 4: explicit vs implicit reward scaling per cell that ran both, with the LME test.

    Per scaling, the median of the runs' median o_goal and of their std; the p-value is the
    same pairwise mixed-effects test as the main table's (explicit against implicit).
    None when the input has no `scaling` column or no cell ran both.

    Raises:
        ValueError: for an unknown grouping.
    """
    _check_grouping(grouping)
    if "scaling" not in df.columns:
        return None
    rows = []
    cells = df.dropna(subset=["scaling"]).groupby(CELL_KEYS, sort=False)  # pragma: no mutate
    for keys, cell in cells:  # (the pragma: pandas reads sort=None as False, the input order)
        parts = {name: cell[cell["scaling"] == name] for name in SCALINGS}
        if any(part.empty for part in parts.values()):
            continue
        # `zip` gets one key per name: `strict` cannot matter
        row: dict[str, Any] = dict(zip(CELL_KEYS, keys, strict=True))  # pragma: no mutate
        for name, part in parts.items():
            # (the pragma: pandas reads dropna=None as False)
            per_run = part.groupby("optimisation_seed", dropna=False)  # pragma: no mutate
            row[f"{name}_median"] = float(per_run["o_goal_mean"].median().median())
            row[f"{name}_median_std"] = float(per_run["o_goal_std"].median().median())
        test = mixed_effects_test(
            parts[SCALINGS[0]]["o_goal_mean"],
            parts[SCALINGS[1]]["o_goal_mean"],
            # (the pragma: a run's label need only differ from the other scaling's)
            _groups(parts[SCALINGS[0]], grouping, SCALINGS[0]),  # pragma: no mutate
            _groups(parts[SCALINGS[1]], grouping, SCALINGS[1]),
        )
        row.update(
            p_value=test.p_value,
            p_white=test.p_white,
            p_shapiro=test.p_shapiro,
            significant=test.p_value < SIGNIFICANCE,  # pragma: no mutate (p = 0.05 exactly)
        )
        rows.append(row)
    return pd.DataFrame(rows) if rows else None
