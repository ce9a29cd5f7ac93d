"""The paper's per-column tests on small literal tables, without the published data.

Each LME row is recomputed here from the rows of its own column and cells only, with
`mixed_effects_test` called directly; a column or cell filter that lets other rows in, a
misnamed field, or a skipped comparison gives other rows.
"""

from __future__ import annotations

import math

import pandas as pd
import pytest
from helpers_tidy import tidy_rows

from analysis.schema import Source, validate
from analysis.stats import mixed_effects_test
from analysis.tables import LME_COLUMNS, column_tests, scaling_table

SRC = Source("literal")


def _runs(level: float, spread: float) -> list[list[float]]:
    return [[level + spread * (r + 0.5 * e) for e in range(4)] for r in range(3)]


def _table() -> pd.DataFrame:
    parts = []
    for env, shift in (("ant", 40.0), ("lunar", 0.0)):
        cells = {
            ("base", "base"): [[180.0 + shift + e for e in range(6)]],
            ("dehb", "dehb"): _runs(100.0 + shift, 3.0),  # the best (o_goal is minimised)
            ("dehb", "rs"): _runs(104.0 + shift, 5.0),
            ("base", "dehb"): _runs(150.0 + shift, 2.0),
        }
        parts.append(tidy_rows(cells, environment=env))
    return validate(pd.concat(parts, ignore_index=True), SRC)


def _cell(df, env, hpo, rpo):
    return df[(df["environment"] == env) & (df["hpo"] == hpo) & (df["rpo"] == rpo)]


@pytest.mark.parametrize("grouping", ["run", "paper"])
def test_each_lme_row_compares_the_best_cell_with_one_other_of_its_own_column(grouping):
    df = _table()
    perf, lme = column_tests(df, "o_goal", grouping)
    assert list(lme.columns) == list(LME_COLUMNS)
    # every non-best optimisation cell of each column, in the experiments' order
    assert list(zip(lme["environment"], lme["hpo"], lme["rpo"], strict=True)) == [
        (env, hpo, rpo)
        for env in ("ant", "lunar")
        for hpo, rpo in (("base", "dehb"), ("dehb", "rs"))
    ]
    for row in lme.itertuples():
        best = _cell(df, row.environment, "dehb", "dehb")
        other = _cell(df, row.environment, row.hpo, row.rpo)
        runs_best = [str(r) for r in best["optimisation_seed"]]
        runs_other = [str(r) for r in other["optimisation_seed"]]
        if grouping == "run":
            runs_best = [f"best:{r}" for r in runs_best]
            runs_other = [f"other:{r}" for r in runs_other]
        expected = mixed_effects_test(
            best["o_goal_mean"], other["o_goal_mean"], runs_best, runs_other
        )
        assert (row.algorithm, row.objective, row.metric, row.grouping) == (
            "ppo",
            "single",
            "o_goal",
            grouping,
        )
        assert (row.best_hpo, row.best_rpo) == ("dehb", "dehb")
        for field in ("p_value", "p_white", "p_shapiro", "n_outliers"):
            got, want = getattr(row, field), getattr(expected, field)
            assert got == want or (math.isnan(got) and math.isnan(want)), field
        assert row.significant == (expected.p_value < 0.05)
    assert perf["p_value"].dtype == float
    baseline = (perf["hpo"] == "base") & (perf["rpo"] == "base")
    tested = perf[~perf["best"] & ~baseline]
    assert tested["p_value"].notna().all() and len(tested) == 4


def test_the_baseline_competes_only_when_asked_or_when_it_is_alone():
    cells = {("base", "base"): [[10.0, 11.0, 12.0, 13.0]], ("dehb", "dehb"): _runs(100.0, 1.0)}
    df = validate(tidy_rows(cells), SRC)
    perf, _ = column_tests(df, "o_goal", "run")
    assert perf.set_index(["hpo", "rpo"])["best"].to_dict() == {
        ("base", "base"): False,
        ("dehb", "dehb"): True,
    }
    perf, lme = column_tests(df, "o_goal", "run", baselines_compete=True)
    assert perf.set_index(["hpo", "rpo"]).loc[("base", "base"), "best"]
    assert list(zip(lme["hpo"], lme["rpo"], strict=True)) == [("dehb", "dehb")]
    alone = validate(tidy_rows({("base", "base"): [[10.0, 11.0, 12.0]]}), SRC)
    perf, lme = column_tests(alone, "o_goal", "run")
    assert perf["best"].tolist() == [True] and lme.empty
    assert list(lme.columns) == list(LME_COLUMNS)  # an empty table still has its columns


def test_the_performance_rows_come_single_objective_first():
    cells = {("base", "base"): [[10.0, 11.0, 12.0]], ("dehb", "dehb"): _runs(5.0, 1.0)}
    df = validate(
        pd.concat(
            [tidy_rows(cells, objective="multi"), tidy_rows(cells, objective="single")],
            ignore_index=True,
        ),
        SRC,
    )
    perf, _ = column_tests(df, "o_goal", "run")
    assert perf["objective"].tolist() == ["single", "single", "multi", "multi"]
    assert not isinstance(perf["objective"].dtype, pd.CategoricalDtype)  # plain labels again


def test_the_best_cell_is_chosen_on_whole_numbers_by_default():
    # medians 100.2 and 99.9: equal once rounded to 0 decimals, so the experiments' order
    # decides (dehb/rs before dehb/dehb); with one decimal the lower median wins
    cells = {
        ("base", "base"): [[500.0]],
        ("dehb", "rs"): [[100.0, 100.2, 100.5], [99.9, 100.2, 100.6], [100.1, 100.2, 100.3]],
        ("dehb", "dehb"): [[99.7, 99.9, 100.4], [99.5, 99.9, 100.1], [99.8, 99.9, 99.95]],
    }
    df = validate(tidy_rows(cells), SRC)
    best = column_tests(df, "o_goal", "run")[0].set_index(["hpo", "rpo"])["best"]
    assert best[("dehb", "rs")] and not best[("dehb", "dehb")]
    best = column_tests(df, "o_goal", "run", decimals=1)[0].set_index(["hpo", "rpo"])["best"]
    assert best[("dehb", "dehb")]


def test_an_unknown_grouping_is_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match=r"^unknown grouping 'cell'; allowed: run, paper$"):
        column_tests(_table(), "o_goal", "cell")


def _scaled(cells, scaling, **kwargs):
    return tidy_rows(cells, **kwargs).assign(scaling=scaling)


@pytest.mark.parametrize("grouping", ["run", "paper"])
def test_table_4_holds_each_cell_that_ran_both_scalings_with_its_own_test(grouping):
    explicit = {("dehb", "dehb"): _runs(100.0, 3.0), ("base", "base"): [[50.0, 52.0, 57.0]]}
    # the implicit baseline has one training more: each side's labels come from its own rows
    implicit = {("dehb", "dehb"): _runs(90.0, 4.0), ("base", "base"): [[60.0, 61.0, 66.0, 63.0]]}
    parts = [
        _scaled({("dehb", "rs"): _runs(10.0, 1.0)}, "explicit", environment="lunar"),  # one only
        _scaled(explicit, "explicit", environment="ant"),
        _scaled(implicit, "implicit", environment="ant"),
    ]
    df = validate(pd.concat(parts, ignore_index=True), SRC)
    df.loc[df["o_goal_std"].index, "o_goal_std"] = [float(i % 7) for i in range(len(df))]
    table = scaling_table(df, grouping)
    assert list(zip(table["environment"], table["hpo"], table["rpo"], strict=True)) == [
        ("ant", "dehb", "dehb"),
        ("ant", "base", "base"),
    ]  # lunar ran one scaling: not in Table 4
    for row in table.itertuples():
        cell = {
            s: df[(df["environment"] == "ant") & (df["hpo"] == row.hpo) & (df["scaling"] == s)]
            for s in ("explicit", "implicit")
        }
        for scaling, part in cell.items():
            runs = part.groupby("optimisation_seed", dropna=False)  # the baseline: one run
            assert getattr(row, f"{scaling}_median") == runs["o_goal_mean"].median().median()
            assert getattr(row, f"{scaling}_median_std") == runs["o_goal_std"].median().median()
        labels = {
            s: [str(r) if grouping == "paper" else f"{s}:{r}" for r in cell[s]["optimisation_seed"]]
            for s in cell
        }
        expected = mixed_effects_test(
            cell["explicit"]["o_goal_mean"],
            cell["implicit"]["o_goal_mean"],
            labels["explicit"],
            labels["implicit"],
        )
        assert (row.p_value, row.p_white, row.p_shapiro) == (
            expected.p_value,
            expected.p_white,
            expected.p_shapiro,
        )
        assert row.significant == (expected.p_value < 0.05)
    assert scaling_table(validate(parts[0], SRC)) is None  # no cell ran both


def test_the_performance_rows_follow_the_papers_environment_order_not_the_alphabet():
    perf, _ = column_tests(_table(), "o_goal", "run")  # the input holds ant before lunar
    assert list(dict.fromkeys(perf["environment"])) == ["lunar", "ant"]  # the paper's order


def test_o_goal_follows_the_tasks_direction_and_a_return_is_always_maximised():
    from analysis.tables import metric_direction

    assert metric_direction("o_goal", "minimize") == "minimize"
    assert metric_direction("o_goal", "maximize") == "maximize"
    assert metric_direction("default_return", "minimize") == "maximize"


def test_table_4_refuses_an_unknown_grouping_and_groups_by_run_by_default():
    explicit = tidy_rows({("dehb", "dehb"): _runs(10.0, 1.0)}).assign(scaling="explicit")
    implicit = tidy_rows({("dehb", "dehb"): _runs(14.0, 1.0)}).assign(scaling="implicit")
    df = validate(pd.concat([explicit, implicit], ignore_index=True), SRC)
    with pytest.raises(ValueError, match=r"^unknown grouping 'runs'; allowed: run, paper$"):
        scaling_table(df, "runs")
    pd.testing.assert_frame_equal(scaling_table(df), scaling_table(df, "run"))
