"""The paper's numbers from the published raw data (../shared/reference); skips where absent."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from helpers_tidy import REFERENCE

from analysis.configurations import best_configurations
from analysis.io import PUBLISHED_INCUMBENTS, read_evaluations, read_incumbents
from analysis.tables import column_tests

pytestmark = pytest.mark.skipif(
    not (REFERENCE / "optimisation_experiments").is_dir(),
    reason=f"published reference data not found at {REFERENCE}",
)


@pytest.fixture(scope="module")
def published():
    return read_evaluations(REFERENCE)


@pytest.fixture(scope="module")
def paper_tables(published):
    return column_tests(published, "o_goal", "paper")


def test_every_row_is_kept(published):
    assert len(published) == 2670


def _cell(perf, env, algo, objective, hpo, rpo):
    hit = perf[
        (perf["environment"] == env)
        & (perf["algorithm"] == algo)
        & (perf["objective"] == objective)
        & (perf["hpo"] == hpo)
        & (perf["rpo"] == rpo)
    ]
    assert len(hit) == 1
    return hit.iloc[0]


def test_calibration_cells(paper_tables):
    perf, _ = paper_tables
    base = _cell(perf, "lunar", "ppo", "single", "base", "base")
    assert (round(base["median"]), round(base["median_std"])) == (273, 11)
    combined = _cell(perf, "lunar", "ppo", "single", "dehb", "dehb")
    assert (round(combined["median"]), round(combined["median_std"])) == (234, 25)
    assert combined["best"] and combined["bold"]
    # the baseline cell spans both objective columns, also where the multi rows are missing
    for env, algo in (("ant", "ppo"), ("humanoid", "sac")):
        single, multi = (_cell(perf, env, algo, o, "base", "base") for o in ("single", "multi"))
        assert single["median"] == multi["median"] and multi["n_evaluations"] == 10


def test_the_paper_bold_rule_never_lets_the_baseline_compete(published, paper_tables):
    """The paper bolds the best optimisation experiment of a column and those not
    significantly worse; the baseline is printed but never bold (the three cells where the
    baseline was bolded before: LunarLander PPO single and multi 273, Ant SAC single 8054)."""
    perf, lme = paper_tables
    baselines = perf[(perf["hpo"] == "base") & (perf["rpo"] == "base")]
    assert len(baselines) and not baselines["bold"].any() and not baselines["best"].any()
    assert not ((lme["hpo"] == "base") & (lme["rpo"] == "base")).any()  # never tested
    for env, algo, objective in (
        ("lunar", "ppo", "single"),
        ("lunar", "ppo", "multi"),
        ("ant", "sac", "single"),
    ):
        assert not _cell(perf, env, algo, objective, "base", "base")["bold"]
    best = perf[perf["best"]]
    assert len(best) == perf.groupby(["environment", "algorithm", "objective"]).ngroups
    # on request the baseline competes again: it is then best where its median is
    old, _ = column_tests(published, "o_goal", "paper", baselines_compete=True)
    assert _cell(old, "ant", "sac", "single", "base", "base")["bold"]


def test_calibration_lme(paper_tables):
    _, lme = paper_tables
    row = lme[
        (lme["environment"] == "lunar")
        & (lme["algorithm"] == "ppo")
        & (lme["objective"] == "single")
        & (lme["hpo"] == "base")
        & (lme["rpo"] == "dehb")
    ].iloc[0]
    assert (row["best_hpo"], row["best_rpo"]) == ("dehb", "dehb")
    assert f"{row['p_value']:.1e}" == "8.1e-06"
    assert f"{row['p_white']:.3f}" == "0.006"
    assert row["n_outliers"] == 4 and row["significant"]


def test_run_grouping_differs_from_the_paper_grouping(published, paper_tables):
    _, by_run = column_tests(published, "o_goal", "run")
    _, paper = paper_tables
    merged = by_run.merge(
        paper, on=["environment", "algorithm", "objective", "metric", "hpo", "rpo"]
    )
    assert len(merged) == len(paper)
    assert (merged["p_value_x"] != merged["p_value_y"]).any()


# protocol.md section 6: the best configurations, and where each came from
PAPER_BEST = {
    ("lunar", "ppo"): ("multi", "base", "dehb", 5, 207),
    ("ant", "ppo"): ("single", "dehb", "base", 3, 8214),
    ("humanoid", "ppo"): ("multi", "dehb", "dehb", 4, 6068),
    ("lunar", "sac"): ("single", "dehb", "dehb", 1, 161),
    ("ant", "sac"): ("single", "dehb", "rs", 1, 8470),
    ("humanoid", "sac"): ("single", "dehb", "rs", 2, 6584),
    ("wipe", "sac"): ("single", "dehb", "dehb", 5, 137),
}


def test_best_configurations_match_the_paper(published):
    best = best_configurations(published).set_index(["environment", "algorithm"])
    for key, (objective, hpo, rpo, seed, value) in PAPER_BEST.items():
        row = best.loc[key]
        assert (row["objective"], row["hpo"], row["rpo"], row["optimisation_seed"]) == (
            objective,
            hpo,
            rpo,
            seed,
        ), key
        assert round(row["median"]) == value, key
    lunar_ppo = json.loads(best.loc[("lunar", "ppo"), "configuration"])
    assert any(
        abs(v - 3.0786) < 1e-3 for v in lunar_ppo.values() if isinstance(v, float)
    )  # dist weight 3.0786


# protocol.md section 6 in display units (gamma the discount, weights as multipliers)
PAPER_BEST_DISPLAY = {
    ("lunar", "ppo"): {"gamma": 0.999, "distance": 3.0786, "velocity": 0.9890, "tilt": 0.22286},
    ("ant", "ppo"): {"learning rate": 0.0011224, "gamma": 0.96421, "entropy coef": 0.034521},
    ("humanoid", "ppo"): {"gamma": 0.96203, "GAE lambda": 0.96608, "forward": 9.2875},
    ("lunar", "sac"): {"gamma": 0.98862, "tau": 0.077154, "distance": 5.9019, "legs": 5.4652},
    ("ant", "sac"): {"gamma": 0.98297, "healthy": 0.13697, "alpha": 7.4478},
    ("humanoid", "sac"): {"gamma": 0.96861, "ctrl": 0.91656, "alpha": 7.4024},
    ("wipe", "sac"): {"gamma": 0.83018, "unit_wiped_reward": 82.396, "learning rate": 0.00031010},
}


def test_best_configurations_in_display_units_are_the_papers(published):
    best = best_configurations(published).set_index(["environment", "algorithm"])
    for key, expected in PAPER_BEST_DISPLAY.items():
        shown = dict(
            (name, float(value))
            for name, value in (
                p.rsplit(" ", 1) for p in best.loc[key, "display_configuration"].split(", ")
            )
        )
        for name, value in expected.items():
            assert shown[name] == pytest.approx(value, rel=1e-4), (key, name)
        assert best.loc[key, "return_median"] == best.loc[key, "return_median"]  # not NaN


def test_the_reports_data_quirks_are_the_published_datas(published):
    from analysis.landscapes import landscape_copies
    from analysis.report import incumbent_quirks, landscape_quirks, table_quirks

    assert table_quirks(published) == [
        "5 optimisation run(s) have an evaluation seed more than once",
        "3 row(s) have a negative default-shaped return std",
        "wipe sac single base/dehb run 3 evaluation seed 15: o_goal mean 1.155 with std 426, "
        "more than any 128 non-negative episodes can have (kept as given)",
    ]
    grids = sorted((REFERENCE / "landscape_analysis").glob("*.csv"))
    # the angle-weight file holds learning-rate x distance (its header says so): the copy
    assert landscape_quirks(landscape_copies(grids)) == [
        "landscape learning-rate_angle-weight is a byte copy of learning-rate_distance-weight: "
        "its panel is marked, not drawn"
    ]
    flipped = incumbent_quirks(read_incumbents(REFERENCE / PUBLISHED_INCUMBENTS))
    assert len(flipped) == 2 and all("ant ppo multi dehb/dehb" in q for q in flipped)


def test_incumbent_trajectories(published):
    inc = read_incumbents(REFERENCE / PUBLISHED_INCUMBENTS)
    assert (
        inc.groupby(
            ["algorithm", "environment", "objective", "hpo", "rpo", "optimisation_seed"]
        ).ngroups
        == 254
    )
    flipped = (
        inc[inc["sign_corrected"]]
        .groupby(["algorithm", "environment", "objective", "optimisation_seed"])
        .size()
    )
    assert list(flipped.index) == [("ppo", "ant", "multi", 2), ("ppo", "ant", "multi", 3)]
    lunar = inc[inc["environment"] == "lunar"]
    assert (lunar["incumbent_value"] > 0).all()  # landing times
    final = (
        inc.sort_values("step")
        .groupby(["algorithm", "environment", "objective", "hpo", "rpo", "optimisation_seed"])[
            "incumbent_value"
        ]
        .last()
    )
    assert isinstance(final, pd.Series) and (final.xs("ant", level="environment") > 0).all()


def test_the_papers_figures_by_name_from_the_published_data(tmp_path):
    """Figures 2-5 and 9-10 by the paper's names, vector PDF and 200-dpi PNG, the copied
    landscape's panel marked, not drawn."""
    from PIL import Image

    from analysis.cli import main
    from analysis.landscapes import landscape_cell

    out = tmp_path / "figures"
    assert main(["figures", "--input", str(REFERENCE), "--out", str(out)]) == 0
    names = [
        *(
            f"{a}_{kind}"
            for a in ("ppo", "sac")
            for kind in ("boxplots_aggregated", "boxplots_separated", "incumbent_performance")
        ),
        "landscape_rewmin",
        "landscape_algmin",
    ]
    assert {p.name for p in out.iterdir()} == {
        f"{n}.{s}" for n in names for s in ("png", "pdf", "json")
    } | {"quirks.json"}
    for name in names:
        with Image.open(out / f"{name}.png") as png:
            dpi = png.info["dpi"]
        assert dpi == pytest.approx((200, 200), abs=0.1)
        pdf = (out / f"{name}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF") and b"/Font" in pdf  # text as text
        if not name.startswith("landscape"):  # (a landscape's colour bar is an image)
            assert b"/Subtype /Image" not in pdf  # every mark a vector
    quirks = json.loads((out / "quirks.json").read_text())
    assert any("learning-rate_angle-weight" in q and "not drawn" in q for q in quirks)
    cells = {landscape_cell(p.stem) for p in (REFERENCE / "landscape_analysis").glob("*.csv")}
    assert len(cells) == 9 and None not in cells  # the 3 x 3 grid, from the file names


def test_the_papers_multi_objective_baseline_line_on_its_convention(published):
    """PPO Ant multi: the paper's figure draws its baseline at 2854 (its convention, from the
    baseline cell); the stated scalarisation puts it at 3384."""
    from analysis.figures import baseline_value

    paper = baseline_value(published, "ppo", "ant", "multi", "paper")
    stated = baseline_value(published, "ppo", "ant", "multi", "stated")
    assert paper is not None and round(paper[0]) == 2854 and "the paper's" in paper[1]
    assert stated is not None and round(stated[0]) == 3384
