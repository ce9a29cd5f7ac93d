"""Medians, std, CV, tie-breaking, baseline handling, bold logic and the LME test on literal data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers_tidy import tidy_rows

from analysis.aggregate import summarise_cells, with_baselines_per_objective
from analysis.schema import Source, validate
from analysis.stats import (
    _fit,
    interquartile_mean,
    mixed_effects_test,
    probability_of_improvement,
    stratified_resamples,
)
from analysis.tables import best_cell, column_tests

SRC = Source("literal")


def _cells(df):
    return validate(df, SRC)


def test_median_of_run_medians_std_and_cv():
    df = _cells(
        tidy_rows(
            {
                ("base", "base"): [[100.0, 300.0, 200.0]],
                ("dehb", "dehb"): [[10.0, 20.0, 90.0], [50.0, 60.0, 70.0], [1.0, 2.0, 3.0]],
            },
            std=4.0,
        )
    )
    cells = summarise_cells(df, "o_goal").set_index(["hpo", "rpo"])
    assert cells.loc[("base", "base"), "median"] == 200.0
    assert cells.loc[("base", "base"), ["n_runs", "n_evaluations"]].tolist() == [1, 3]
    assert cells.loc[("dehb", "dehb"), "median"] == 20.0  # median of run medians 20, 60, 2
    assert cells.loc[("dehb", "dehb"), ["n_runs", "n_evaluations"]].tolist() == [3, 9]
    assert cells.loc[("dehb", "dehb"), "median_std"] == 4.0
    # true CV per training = 100 * 4 / mean; median over runs of run medians: runs give 20, 400/60, 200
    assert cells.loc[("dehb", "dehb"), "median_cv_percent"] == pytest.approx(100 * 4 / 20)


def test_baseline_appears_in_each_objective_column():
    single = tidy_rows(
        {("base", "base"): [[1.0, 2.0]], ("dehb", "dehb"): [[3.0]]}, objective="single"
    )
    multi = tidy_rows({("dehb", "dehb"): [[4.0]]}, objective="multi")
    rows = with_baselines_per_objective(_cells(pd.concat([single, multi])))
    base = rows[(rows["hpo"] == "base") & (rows["rpo"] == "base")]
    assert sorted(base["objective"]) == ["multi", "multi", "single", "single"]


def test_best_cell_rounds_and_breaks_ties_by_row_order():
    cells = pd.DataFrame({"median": [200.4, 199.6, 250.0], "rank": [4, 1, 2]})
    assert (
        best_cell(cells, "minimize", 0) == 1
    )  # 200 == 200 after rounding: base/dehb (rank 1) wins
    assert best_cell(cells, "minimize", 1) == 1
    assert best_cell(cells, "maximize", 0) == 2
    cells = pd.DataFrame({"median": [200.4, 199.6], "rank": [1, 4]})
    assert best_cell(cells, "minimize", 0) == 0
    assert best_cell(cells, "minimize", 1) == 1  # with one decimal the values differ


def test_bold_is_best_or_not_significantly_worse(rng):
    runs = lambda mu: [list(mu + rng.normal(0, 5, 10)) for _ in range(5)]  # noqa: E731
    df = _cells(
        tidy_rows(
            {
                ("base", "dehb"): runs(300.0),
                ("dehb", "base"): runs(200.0),
                ("dehb", "dehb"): runs(200.0),
            }
        )
    )
    perf, lme = column_tests(df, "o_goal", "run")
    perf = perf.set_index(["hpo", "rpo"])
    best = perf[perf["best"]]
    assert len(best) == 1 and best["bold"].all() and best["p_value"].isna().all()
    assert best.index[0] in {("dehb", "base"), ("dehb", "dehb")}
    twin = ({("dehb", "base"), ("dehb", "dehb")} - {best.index[0]}).pop()
    assert perf.loc[twin, "p_value"] >= 0.05 and perf.loc[twin, "bold"]  # same mean: not different
    assert perf.loc[("base", "dehb"), "p_value"] < 1e-6 and not perf.loc[("base", "dehb"), "bold"]
    assert set(lme["significant"]) == {True, False}
    # default-shaped return is maximised (it is -o_goal here), so the same cell is best
    perf_ret, _ = column_tests(df, "default_return", "run")
    assert perf_ret.set_index(["hpo", "rpo"]).loc[best.index[0], "best"]


def _two_cells(rng, effect, n_runs=5, n=10, run_sd=0.3):
    def cell(mu):
        values, groups = [], []
        for r in range(n_runs):
            offset = rng.normal(0, run_sd)
            values += list(mu + offset + rng.normal(0, 1, n))
            groups += [str(r)] * n
        return np.array(values), groups

    return cell(0.0), cell(effect)


def test_lme_detects_a_known_effect(rng):
    (a, ga), (b, gb) = _two_cells(rng, effect=2.0)
    result = mixed_effects_test(a, b, ga, [f"b{g}" for g in gb])
    assert result.p_value < 1e-3
    assert result.p_white > 0.05 and result.p_shapiro > 0.05  # equal spread, normal noise


def test_the_diagnostics_see_unequal_spread_and_skew():
    rng = np.random.default_rng(3)
    groups = [str(g) for g in range(5) for _ in range(20)]
    # cell b spreads 10x wider: White's test of the refit residuals rejects equal variance
    wide = mixed_effects_test(rng.normal(0, 1, 100), rng.normal(1, 10, 100), groups, groups)
    assert wide.p_white < 0.01
    # exponential noise: Shapiro-Wilk rejects normal residuals
    skewed = mixed_effects_test(
        rng.exponential(1, 100), 1 + rng.exponential(1, 100), groups, groups
    )
    assert skewed.p_shapiro < 0.01


def test_lme_false_positive_rate_without_effect(rng):
    rejections = 0
    for _ in range(20):
        (a, ga), (b, gb) = _two_cells(rng, effect=0.0)
        rejections += mixed_effects_test(a, b, ga, [f"b{g}" for g in gb]).p_value < 0.05
    assert rejections <= 4  # nominal 5%: 1 of 20 expected, 4 is P < 2% by the binomial


def test_outliers_beyond_two_sd_are_removed(rng):
    a = rng.normal(0, 1, 30)
    b = rng.normal(0, 1, 30)
    b[0] = 25.0
    result = mixed_effects_test(a, b, ["g"] * 30, ["h"] * 30)
    assert result.n_outliers == 1
    # the refit excludes it: the same z-normalised frame fitted without b[0] gives the
    # reported p-value, fitted with it does not
    values = np.concatenate([a, b])
    frame = pd.DataFrame(
        {
            "value": (values - values.mean()) / values.std(),
            "experiment": ["a"] * 30 + ["b"] * 30,
            "group": ["g"] * 30 + ["h"] * 30,
        }
    )
    assert result.p_value == pytest.approx(_fit(frame.drop(index=30))[0], rel=1e-6)
    assert result.p_value != pytest.approx(_fit(frame)[0], rel=1e-2)


def test_identical_constant_cells_are_not_different():
    result = mixed_effects_test([1000.0] * 5, [1000.0] * 5, list("abcde"), list("abcde"))
    assert result.p_value == 1.0 and result.n_outliers == 0


def test_iqm_and_probability_of_improvement_on_literal_arrays():
    assert interquartile_mean([1.0, 2.0, 3.0, 4.0, 100.0, 6.0, 7.0, 8.0]) == pytest.approx(
        np.mean([3, 4, 6, 7])
    )
    assert probability_of_improvement([3.0, 4.0], [1.0, 3.0], maximize=True) == pytest.approx(
        (1 + 0.5 + 1 + 1) / 4
    )
    assert probability_of_improvement([3.0, 4.0], [1.0, 3.0], maximize=False) == pytest.approx(
        0.5 / 4
    )
    batched = probability_of_improvement(
        np.array([[3.0, 4.0], [0.0, 0.0]]), np.array([[1.0, 3.0], [1.0, 1.0]]), True
    )
    np.testing.assert_allclose(batched, [3.5 / 4, 0.0])


def test_stratified_bootstrap_is_seeded_and_keeps_strata():
    strata = [np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0])]
    a = stratified_resamples(strata, 50, np.random.default_rng(7))
    b = stratified_resamples(strata, 50, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (50, 5)
    assert set(np.unique(a[:, :3])) <= {1.0, 2.0, 3.0} and set(np.unique(a[:, 3:])) <= {10.0, 20.0}


def test_the_parenthesised_std_and_the_cv_are_medians_of_run_medians():
    # per-training means and stds that vary within and between runs, so a mean, a pooled
    # median or a median of run means each gives another number than the paper's rule
    means = [[1.0, 2.0, 9.0], [3.0, 4.0, 20.0], [10.0, 10.0, 40.0]]
    stds = [[1.0, 2.0, 30.0], [5.0, 6.0, 7.0], [100.0, 8.0, 9.0]]
    df = tidy_rows({("dehb", "dehb"): means})
    df["o_goal_std"] = [s for run in stds for s in run]
    cell = summarise_cells(_cells(df), "o_goal").iloc[0]
    assert cell["median"] == 4.0  # run medians 2, 4, 10 (their mean: 5.33; pooled: 9)
    assert cell["median_std"] == 6.0  # run medians 2, 6, 9 (their mean: 5.67; pooled: 7)
    # CV per training, 100 * std / |mean|: run 1: 100, 100, 333.3 -> 100; run 2: 166.7, 150,
    # 35 -> 150; run 3: 1000, 80, 22.5 -> 80; the median of 100, 150, 80
    assert cell["median_cv_percent"] == pytest.approx(100.0)


def _shared_run_offsets(effect: float) -> pd.DataFrame:
    """Two cells whose run k trains 10 k higher in both (a shared run effect), `b` lower by
    `effect`: what the paper's grouping (run labels shared across cells) absorbs."""
    wiggle = [0.0, 0.3, -0.3, 0.1, -0.1]
    cells = {
        ("dehb", "dehb"): [[10.0 * k + effect + w for w in wiggle] for k in range(1, 6)],
        ("dehb", "rs"): [[10.0 * k + w + 0.05 * k for w in wiggle] for k in range(1, 6)],
    }
    return _cells(tidy_rows(cells, direction="maximize"))


def test_the_two_groupings_of_the_mixed_model_are_what_they_say():
    df = _shared_run_offsets(effect=0.5)
    _, paper = column_tests(df, "o_goal", "paper", decimals=2)  # medians 30.5 vs 30.15
    _, run = column_tests(df, "o_goal", "run", decimals=2)
    # shared labels 1..5: the run offsets cancel and the 0.5 shows; labels of their own per
    # cell: the offsets are run-to-run noise ten times the effect, so nothing shows
    assert paper.iloc[0]["p_value"] < 0.01 < 0.2 < run.iloc[0]["p_value"]
    assert (paper.iloc[0]["best_hpo"], paper.iloc[0]["best_rpo"]) == ("dehb", "dehb")


def test_a_spread_no_non_negative_episodes_can_have_is_a_data_quirk():
    from analysis.report import table_quirks

    df = tidy_rows({("dehb", "dehb"): [[10.0, 12.0]]}, environment="wipe", direction="maximize")
    df["n_episodes"] = 10
    df.loc[1, "o_goal_std"] = 12.0 * 3.0 + 0.5  # just above the most 10 episodes of mean 12 reach
    quirks = table_quirks(_cells(df))
    assert len(quirks) == 1 and "evaluation seed 12: o_goal mean 12 with std 36.5" in quirks[0]
    df.loc[1, "o_goal_std"] = 12.0 * 3.0  # all of it in one episode: possible
    assert table_quirks(_cells(df)) == []
    signed = df.assign(o_goal_mean=[-1.0, 12.0])  # an objective that can be negative: no bound
    signed.loc[1, "o_goal_std"] = 1000.0
    assert table_quirks(_cells(signed)) == []


def test_a_cell_the_papers_grouping_marks_the_other_way_is_marked(tmp_path):
    """Under our grouping dehb/rs is not significantly worse (bold); under the paper's it is
    (not bold): its cell carries the `+` mark, and the legend says what it means."""
    from analysis.cli import write_tables

    wiggle = [0.0, 0.3, -0.3, 0.1, -0.1]
    cells = {
        ("dehb", "dehb"): [[10.0 * k + 0.5 + w for w in wiggle] for k in range(1, 6)],
        ("dehb", "rs"): [[10.0 * k + w + 0.05 * k for w in wiggle] for k in range(1, 6)],
    }  # _shared_run_offsets(0.5), as a file
    tidy_rows(cells, direction="maximize").to_csv(tmp_path / "e.csv", index=False)
    for grouping, marked in (("run", True), ("paper", False)):
        write_tables(tmp_path / "e.csv", tmp_path / grouping, grouping, 2, 20, 0)
        md = (tmp_path / grouping / "task_performance.md").read_text()
        tex = (tmp_path / grouping / "task_performance.tex").read_text()
        rs = next(line for line in md.splitlines() if line.startswith("| dehb/rs"))
        assert rs.endswith(")**+ | - |") is marked and ("+: bold the other way" in md) is marked
        assert ("$^{+}$" in tex) is marked
        assert "| dehb/dehb | **" in md and ")**+" not in md.split("| dehb/dehb |")[1][:12]


def test_the_iqm_and_improvement_of_one_sample_are_floats_and_batches_go_by_row():
    rows = np.array(
        [[1.0, 2.0, 3.0, 4.0, 100.0, 6.0, 7.0, 8.0], [8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0]]
    )
    assert type(interquartile_mean(rows[0])) is float
    np.testing.assert_allclose(interquartile_mean(rows), [np.mean([3, 4, 6, 7]), 4.5])  # by row
    assert type(probability_of_improvement([3.0, 4.0], [1.0, 3.0], maximize=True)) is float


def test_a_bootstrap_draws_every_member_of_a_stratum():
    draws = stratified_resamples([np.array([1.0, 2.0, 3.0])], 200, np.random.default_rng(0))
    assert set(np.unique(draws)) == {1.0, 2.0, 3.0}


def test_an_lme_test_needs_values_and_one_label_each_but_one_value_is_enough():
    for a, b, ga, gb in (
        ([], [1.0], [], ["x"]),
        ([1.0], [], ["x"], []),
        ([1.0, 2.0], [3.0], ["x"], ["y"]),
        ([1.0], [3.0, 4.0], ["x"], ["y"]),
    ):
        with pytest.raises(
            ValueError, match=r"^both cells need values, one group label per value$"
        ):
            mixed_effects_test(a, b, ga, gb)
    one = mixed_effects_test([5.0], [1.0, 2.0, 3.0, 2.5], ["x"], list("yyzz"))
    assert 0.0 <= one.p_value <= 1.0


def test_identical_constant_cells_have_no_diagnostics():
    result = mixed_effects_test([7.0] * 4, [7.0] * 3, list("abcd"), list("abc"))
    assert (result.p_value, result.n_outliers) == (1.0, 0)
    assert np.isnan(result.p_white) and np.isnan(result.p_shapiro)


def test_the_baseline_is_copied_into_the_objectives_of_its_own_environment_only():
    parts = [
        tidy_rows({("base", "base"): [[1.0, 2.0]], ("base", "dehb"): [[3.0]]}, environment="ant"),
        tidy_rows({("dehb", "base"): [[4.0]]}, environment="ant", objective="multi"),
        tidy_rows({("dehb", "dehb"): [[5.0]]}, environment="lunar"),  # no baseline at all
        tidy_rows({("dehb", "dehb"): [[6.0]]}, environment="wipe", objective="multi"),
        tidy_rows({("base", "base"): [[7.0, 8.0, 9.0]]}, environment="wipe"),
    ]
    rows = with_baselines_per_objective(_cells(pd.concat(parts, ignore_index=True)))
    base = rows[(rows["hpo"] == "base") & (rows["rpo"] == "base")]
    copies = base.groupby(["environment", "objective"])["o_goal_mean"].apply(sorted).to_dict()
    assert copies == {
        ("ant", "single"): [1.0, 2.0],
        ("ant", "multi"): [1.0, 2.0],
        ("wipe", "single"): [7.0, 8.0, 9.0],
        ("wipe", "multi"): [7.0, 8.0, 9.0],
    }
    assert len(rows) == 2 + 1 + 1 + 1 + 1 + 3 + 2 + 3 and list(rows.index) == list(range(len(rows)))


def test_a_cell_summary_has_its_columns_ranks_and_no_old_index():
    df = _cells(tidy_rows({("dehb", "rs"): [[2.0, 4.0]], ("base", "base"): [[0.0, 1.0, 3.0]]}))
    cells = summarise_cells(df, "o_goal")
    assert list(cells.columns) == [
        "environment",
        "algorithm",
        "objective",
        "hpo",
        "rpo",
        "n_runs",
        "n_evaluations",
        "median",
        "median_std",
        "median_cv_percent",
        "direction",
        "rank",
    ]
    assert cells[["hpo", "rpo", "rank"]].values.tolist() == [["base", "base", 0], ["dehb", "rs", 3]]
    assert list(cells.index) == [0, 1]
    # a training whose mean is 0 has no CV: left out of the cell's median, not infinite
    assert cells.loc[0, "median_cv_percent"] == pytest.approx(np.median([500.0, 5 / 3 * 100]))


def test_the_outlier_rule_keeps_a_residual_at_two_sd_and_measures_from_the_mean():
    import numpy as np

    from analysis.stats import within_outlier_bound

    at_bound = np.array([2.0, -2.0, 0, 0, 0, 0, 0, 0])  # mean 0, sd 1: two at exactly 2 sd
    assert within_outlier_bound(at_bound).all()  # "more than 2 sd" drops, 2 sd keeps
    shifted = np.array([10.0] * 9 + [14.0])  # mean 10.4, sd 1.2: 14 is 3 sd off, 10 is 0.33
    assert within_outlier_bound(shifted).tolist() == [True] * 9 + [False]
    spread = np.array([0.0] * 9 + [30.0])  # sd 9: 30 lies 3 sd from the mean 3 (not 2/9 sd)
    assert within_outlier_bound(spread).tolist() == [True] * 9 + [False]


def test_normality_is_tested_from_three_residuals():
    import math

    import numpy as np

    from analysis.stats import normality_p

    assert math.isnan(normality_p(np.array([0.5, -0.5])))  # Shapiro-Wilk needs three
    assert 0.0 < normality_p(np.array([0.5, -0.2, -0.3])) <= 1.0
