"""Every number the paper prints in Table 1 and its mixed-effects table, from the raw data.

The printed values (`../shared/reference/paper_tables/`, transcribed from the paper's LaTeX
source) against what `analysis` computes from the published raw data with the paper's
grouping: all 65 cells of Table 1 (the median and the parenthesised number, rounded as
printed, `<1` where it rounds to 0) and all 37 comparisons (the p-value to the two
significant digits printed, White's p-value to three decimals, the outliers removed). A
mismatch names its cell. Skips where the reference data is absent, as the other reference
tests do.
"""

from __future__ import annotations

import pandas as pd
import pytest
from helpers_tidy import REFERENCE

from analysis.io import read_evaluations
from analysis.tables import column_tests

PAPER_TABLES = REFERENCE / "paper_tables"
CELL = ["environment", "algorithm", "objective", "hpo", "rpo"]

pytestmark = pytest.mark.skipif(
    not (PAPER_TABLES / "table1_task_performance.csv").is_file()
    or not (REFERENCE / "optimisation_experiments").is_dir(),
    reason=f"the paper's printed tables or the published data not found under {REFERENCE}",
)


@pytest.fixture(scope="module")
def computed():
    return column_tests(read_evaluations(REFERENCE), "o_goal", "paper")


def _printed(value: float) -> str:
    """A number as Table 1 prints it: a rounded integer, `<1` for one that rounds to 0."""
    rounded = round(value)
    return "<1" if rounded < 1 else str(rounded)


def _merged(printed: pd.DataFrame, computed: pd.DataFrame) -> pd.DataFrame:
    merged = printed.merge(computed, on=CELL, how="left", suffixes=("_printed", ""))
    assert len(merged) == len(printed)  # no printed cell matches two computed ones
    return merged


def test_every_cell_of_table_1_is_the_papers(computed):
    perf, _ = computed
    printed = pd.read_csv(PAPER_TABLES / "table1_task_performance.csv", dtype=str)
    assert len(printed) == 65
    wrong = [
        f"{'/'.join(row[CELL])}: computed {got}, printed {want}"
        for _, row in _merged(printed, perf).iterrows()
        for got, want in [
            (
                "missing"
                if pd.isna(row["median"])
                else f"{_printed(row['median'])} ({_printed(row['median_std'])})",
                f"{row['median_printed']} ({row['parenthesis_printed']})",
            )
        ]
        if got != want
    ]
    assert not wrong, "\n".join(wrong)


def test_every_mixed_effects_comparison_is_the_papers(computed):
    _, lme = computed
    printed = pd.read_csv(PAPER_TABLES / "lme_task_performance.csv", dtype=str)
    assert len(printed) == 37
    wrong = []
    for _, row in _merged(printed, lme).iterrows():
        if pd.isna(row["p_value"]):
            wrong.append(f"{'/'.join(row[CELL])}: not computed")
            continue
        got = (
            float(f"{row['p_value']:.1e}"),
            float(f"{row['p_white']:.3f}"),
            int(row["n_outliers"]),
        )
        want = (
            float(row["p_value_printed"]),
            float(row["p_white_printed"]),
            int(row["n_outliers_printed"]),
        )
        if got != want:
            wrong.append(
                f"{'/'.join(row[CELL])}: computed (p, White's p, outliers) {got}, printed {want}"
            )
    assert not wrong, "\n".join(wrong)
