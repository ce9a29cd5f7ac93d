"""Tables and figures through the command line, and plot functions' artists."""

from __future__ import annotations

import json
import re

import matplotlib

matplotlib.use("Agg")
import helpers_browser
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from helpers_tidy import run_analysis, tidy_rows
from scipy import stats

from analysis.cli import main
from analysis.io import read_incumbent_table
from analysis.plots import grouped_boxplot, incumbent_curves, landscape_panel
from analysis.schema import InputTableError, Source, validate

PERF_COLUMNS = (
    "environment,algorithm,objective,hpo,rpo,n_runs,n_evaluations,median,median_std,"
    "median_cv_percent,best,p_value,bold"
).split(",")
LME_COLUMNS = (
    "environment,algorithm,objective,metric,hpo,rpo,best_hpo,best_rpo,grouping,p_value,p_white,"
    "p_shapiro,n_outliers,significant"
).split(",")


def _campaign_table(tmp_path):
    rng = np.random.default_rng(0)
    runs = lambda mu: [list(mu + rng.normal(0, 10, 4)) for _ in range(3)]  # noqa: E731
    parts = [
        tidy_rows(
            {
                ("base", "base"): [list(280 + rng.normal(0, 10, 6))],
                ("base", "dehb"): runs(260.0),
                ("dehb", "dehb"): runs(230.0),
            },
            objective=o,
        )
        for o in ("single", "multi")
    ]
    path = tmp_path / "evaluations.csv"
    pd.concat(parts).sample(frac=1.0, random_state=0).to_csv(path, index=False)  # any row order
    return path


def _tables(evaluations, out, reps):
    """`python -m analysis tables` on a table, its exit status."""
    return main(
        ["tables", "--input", str(evaluations), "--out", str(out), "--bootstrap-reps", str(reps)]
    )


def test_tables_command_writes_every_table(tmp_path):
    evaluations = _campaign_table(tmp_path)
    assert _tables(evaluations, tmp_path / "t", reps=50) == 0
    perf = pd.read_csv(tmp_path / "t" / "task_performance.csv")
    assert list(perf.columns) == PERF_COLUMNS
    assert list(pd.read_csv(tmp_path / "t" / "default_shaped.csv").columns) == PERF_COLUMNS
    lme = pd.read_csv(tmp_path / "t" / "lme.csv")
    assert list(lme.columns) == LME_COLUMNS and set(lme["grouping"]) == {"run"}
    # untested: the best cell and the baseline (which never competes) of each column
    assert len(perf) == 6 and perf["p_value"].isna().sum() == 4
    for name in (
        "task_performance",
        "default_shaped",
        "lme",
        "best_configurations",
        "iqm_probability_of_improvement",
    ):
        for suffix in ("csv", "md", "tex"):
            assert (tmp_path / "t" / f"{name}.{suffix}").stat().st_size > 0
        # LaTeX text: no bare special character (an `_` outside math stops pdflatex with
        # "Missing $ inserted"; `>=` prints as an inverted question mark and `=`)
        tex = (tmp_path / "t" / f"{name}.tex").read_text()
        text = re.sub(r"\$[^$]*\$|\\label\{[^}]*\}|^%.*$", "", tex, flags=re.M)  # math, labels
        assert not re.search(r"(?<!\\)[_&%#]", text.replace(" & ", " ")), (name, tex[:400])
        assert ">=" not in tex and "<=" not in tex, name
    caption = (tmp_path / "t" / "task_performance.tex").read_text()
    assert r"o\_goal" in caption and r"p $\geq$ 0.05" in caption
    tex = (tmp_path / "t" / "task_performance.tex").read_text()
    assert r"\toprule" in tex and r"\textbf{" in tex
    for piece in (r"\begin{table}", r"\multirow{3}{*}{LunarLander PPO}", r"\caption{Each cell"):
        assert piece in tex
    assert r"\label{tab:o_goal}" in tex
    assert r"\label{tab:default_return}" in (tmp_path / "t" / "default_shaped.tex").read_text()
    md = (tmp_path / "t" / "task_performance.md").read_text()
    assert "| dehb/dehb | **" in md and "**LunarLander PPO**" in md
    assert (
        md.startswith("_Each cell: the median") and "the baseline (base/base) never competes" in md
    )
    assert "| hpo/rpo | single objective | multi objective |" in md
    # values, computed here from the input: the median of the runs' medians ...
    data = pd.read_csv(evaluations)

    def cell(objective, hpo, rpo):
        mask = (data["objective"] == objective) & (data["hpo"] == hpo) & (data["rpo"] == rpo)
        return data[mask]

    row = perf[(perf["objective"] == "single") & (perf["hpo"] == "base") & (perf["rpo"] == "dehb")]
    runs = cell("single", "base", "dehb").groupby("optimisation_seed")["o_goal_mean"].median()
    assert row["median"].iloc[0] == pytest.approx(runs.median())
    # ... the IQM (25 % trimmed mean) of a cell's trainings ...
    iqm = pd.read_csv(tmp_path / "t" / "iqm_probability_of_improvement.csv")
    order = [f"{h}/{r}" for h, r in zip(iqm["hpo"], iqm["rpo"], strict=True)]
    assert order == 2 * ["base/base", "base/dehb", "dehb/dehb"]  # the fixed row order
    iqm_md = (tmp_path / "t" / "iqm_probability_of_improvement.md").read_text()
    assert all(
        len(cell.strip().split(".")[-1]) == 2
        for cell in iqm_md.splitlines()[2].split("|")[9:12]
        if "." in cell
    )
    base = iqm[(iqm["objective"] == "multi") & (iqm["hpo"] == "base")]
    assert base["iqm"].iloc[0] == pytest.approx(
        stats.trim_mean(cell("multi", "base", "base")["o_goal_mean"], 0.25)
    )
    assert base["iqm_low"].iloc[0] <= base["iqm"].iloc[0] <= base["iqm_high"].iloc[0]
    # ... and the best configuration: the best run of the best cell (landing time: lowest)
    best = pd.read_csv(tmp_path / "t" / "best_configurations.csv")
    single = best[best["objective"] == "single"].iloc[0]
    run_medians = cell("single", "dehb", "dehb").groupby("optimisation_seed")["o_goal_mean"]
    assert single["optimisation_seed"] == run_medians.median().idxmin()
    assert single["median"] == pytest.approx(run_medians.median().min())


def test_figures_and_report_commands(tmp_path):
    evaluations = _campaign_table(tmp_path)
    assert main(["figures", "--input", str(evaluations), "--out", str(tmp_path / "f")]) == 0
    assert {p.name for p in (tmp_path / "f").iterdir()} == {
        "ppo_boxplots_aggregated.png",
        "ppo_boxplots_aggregated.pdf",
        "ppo_boxplots_separated.png",
        "ppo_boxplots_separated.pdf",
        "ppo_boxplots_aggregated.json",  # what each figure draws (figure_manifest)
        "ppo_boxplots_separated.json",
        "quirks.json",  # for the report: none here
    }
    assert _tables(evaluations, tmp_path / "t", reps=20) == 0
    report = tmp_path / "report.md"
    assert (
        main(
            [
                "report",
                "--input",
                str(tmp_path / "t"),
                "--figures",
                str(tmp_path / "f"),
                "--out",
                str(report),
            ]
        )
        == 0
    )
    text = report.read_text()
    assert "## Table 1: Task performance" in text
    assert "![ppo_boxplots_separated](f/ppo_boxplots_separated.png)" in text
    rows = len(pd.read_csv(evaluations))
    assert "- source: an hpo-rs campaign" in text and f"- rows: {rows}" in text  # provenance
    assert f"- input: {evaluations.resolve()}" in text and "- analysis revision: " in text
    assert "## Table 3: Mixed-effects tests" in text
    assert "## Table 4: Best configurations" in text  # numbered as present (no scaling table)
    assert "*Figure 1: PPO: the task objective of every evaluation training" in text
    assert "- mixed-effects grouping: one random intercept per optimisation run" in text
    # the HTML twin travels alone: every figure embedded, and each one decodes as an image
    import base64
    import io
    import re

    import matplotlib.image

    page = report.with_suffix(".html").read_text()
    images = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(images) == 2 and "<figcaption>Figure 2: PPO: the same, one point per" in page
    for data in images:
        pixels = matplotlib.image.imread(io.BytesIO(base64.b64decode(data)), format="png")
        assert pixels.shape[0] > 100 and pixels.std() > 0.01  # decoded, and not blank
    assert "<table" in page and "Data quirks" not in page  # this table has none
    # the formatted tables (bold marks, display names), not the CSVs' dumps
    assert "<strong>" in page and "LunarLander PPO" in page
    assert ">True<" not in page and ">False<" not in page and ">lunar<" not in page


def test_a_campaign_folder_draws_its_incumbents_and_landscapes(tmp_path):
    _campaign_table(tmp_path)
    curves = [
        {
            "environment": "lunar",
            "algorithm": "ppo",
            "objective": objective,
            "hpo": "dehb",
            "rpo": "dehb",
            "optimisation_seed": seed,
            "step": step,
            "incumbent_value": 300.0 - 10 * step - seed,
        }
        for objective in ("single", "multi")
        for seed in (1, 2, 3)
        for step in range(5)
    ]
    pd.DataFrame(curves).to_csv(tmp_path / "incumbents.csv", index=False)
    (tmp_path / "landscapes").mkdir()
    grid = "gamma,distance,final_mean_return\n" + "".join(
        f'{g},{w},"[{200 + g * 100 + w}, {210 + w}]"\n' for g in (1e-4, 1e-2) for w in (0.0, 5.0)
    )
    (tmp_path / "landscapes" / "gamma_distance.csv").write_text(grid)
    # the landscape's list of missing trainings sits beside it and is not a grid
    (tmp_path / "landscapes" / "gamma_distance.missing.csv").write_text("hp_value\n0.1\n")
    assert main(["figures", "--input", str(tmp_path), "--out", str(tmp_path / "f")]) == 0
    names = {p.name for p in (tmp_path / "f").iterdir()}
    assert {
        "ppo_incumbent_performance.png",
        "landscape_rewmin.png",
        "landscape_algmin.pdf",
    } <= names
    assert not any("missing" in n for n in names)


def test_an_incumbent_table_without_its_columns_is_refused(tmp_path):
    path = tmp_path / "incumbents.csv"
    pd.DataFrame({"environment": ["lunar"], "step": [0]}).to_csv(path, index=False)
    with pytest.raises(InputTableError, match=r"incumbents.csv, column `algorithm`: missing"):
        read_incumbent_table(path)


def test_plot_functions_draw_the_expected_artists():
    _, ax = plt.subplots()
    values = {"a": {"single": [1, 2, 3], "multi": [2, 3, 4]}, "b": {"single": [5, 6, 7]}}
    grouped_boxplot(values, hues=("single", "multi"), colors=("r", "b"), baseline=2.5, ax=ax)
    red = [line for line in ax.get_lines() if line.get_color() == "red"]
    assert len(red) == 1 and red[0].get_ydata()[0] == 2.5
    assert [t.get_text() for t in ax.get_xticklabels()] == ["a", "b"]
    boxes = sorted(p.get_path().vertices[:, 0].mean() for p in ax.patches)
    assert len(boxes) == 3 and boxes[0] < 0 < boxes[1] < 0.5 < boxes[2]  # hues side by side
    _, ax = plt.subplots()
    incumbent_curves({"x": [[3, 2, 1], [4, 2, 2]]}, baseline=2.0, legend=False, ax=ax)
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), [3.5, 2.0, 1.5])
    assert ax.get_lines()[1].get_linestyle() == "--" and ax.get_legend() is None
    assert len(ax.collections) == 1  # the min/max band
    grid = pd.DataFrame(
        [
            {
                "hyperparameter": "gamma",
                "weight": "w",
                "hp_value": h,
                "weight_value": w,
                "seed": seed,
                "o_goal": 100 * h + w + 10 * seed,
            }
            for h in (0.01, 0.1)
            for w in (0.0, 1.0, 2.0)
            for seed in (0, 1)
        ]
    )
    from matplotlib.colors import LogNorm

    # rewmin: hyperparameter along x, the best weight per value; algmin transposed as the
    # paper draws it: weight along x, the best hyperparameter per weight along y
    for optimal, line, baseline_x, dot in (
        ("weight", ([0.01, 0.1], [0.0, 0.0]), 0.01, (0.05, 1.5)),
        ("hyperparameter", ([0, 1, 2], [0.01] * 3), 1.0, (1.5, 0.05)),
    ):
        _, ax = plt.subplots()
        mesh = landscape_panel(
            grid,
            optimal=optimal,
            norm=LogNorm(1, 100),
            defaults=(0.01, 1.0),
            incumbents=[(0.05, 1.5)],
            ax=ax,
        )
        np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), line[0])
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), line[1])
        assert mesh.get_array().max() == pytest.approx(100 * 0.1 + 2 + 5)  # the mean over seeds
        assert len(ax.get_lines()) == 3 and len(ax.collections) == 2  # defaults, dots
        assert ax.get_lines()[1].get_xdata()[0] == baseline_x  # the baseline's vertical line
        np.testing.assert_allclose(ax.collections[1].get_offsets()[0], dot)
    plt.close("all")


def test_a_landscape_line_where_every_training_failed_has_no_optimum():
    from matplotlib.colors import LogNorm

    rows = [
        {"hyperparameter": "gamma", "weight": "w", "hp_value": h, "weight_value": w,
         "seed": 0, "o_goal": 1000.0 if h == 0.1 else 10 * h + w}
        for h in (0.01, 0.05, 0.1)
        for w in (0.0, 1.0, 2.0)
    ]  # fmt: skip
    _, ax = plt.subplots()
    mesh = landscape_panel(pd.DataFrame(rows), optimal="weight", norm=LogNorm(1, 1000), ax=ax)
    line = ax.get_lines()[0].get_ydata()
    assert list(line[:2]) == [0.0, 0.0] and np.isnan(line[2])  # 0.1: all 1000, no optimum
    assert mesh.get_rasterized()  # one image in the PDF, no seams between quads
    plt.close("all")


def test_the_landscape_dots_are_the_single_objective_incumbents():
    from analysis.landscapes import landscape_configurations

    df = tidy_rows({("dehb", "dehb"): [[1.0], [2.0]]}, objective="single")
    multi = tidy_rows({("dehb", "dehb"): [[3.0], [4.0]]}, objective="multi")
    both = pd.concat([df, multi], ignore_index=True)
    both["config_json"] = [json.dumps({"algo": {"gamma": g}}) for g in (0.9, 0.95, 0.8, 0.85)]
    both["algorithm"] = "ppo"
    dots = landscape_configurations(both, "dehb", "dehb", "lunar", "ppo", "single")
    assert sorted(dots["gamma"]) == [0.9, 0.95]
    assert len(landscape_configurations(both, "dehb", "dehb", "lunar", "ppo")) == 4


def test_a_far_point_does_not_flatten_the_boxes_and_is_counted():
    _, ax = plt.subplots()
    near = {"a": {"single": [1.0, 2.0, 3.0, 2.5]}, "b": {"single": [2.0, 2.2, 37000.0, 1.8]}}
    grouped_boxplot(near, hues=("single",), colors=("r",), baseline=2.0, ax=ax)
    low, high = ax.get_ylim()
    assert high < 100 and low < 1.0  # the boxes keep their scale
    (note,) = [t for t in ax.texts if "beyond the axis" in t.get_text()]
    assert note.get_text().startswith("1 point(s) beyond the axis (3.7e+04")
    _, ax = plt.subplots()
    grouped_boxplot({"a": {"single": [1.0, 2.0, 3.0, 2.5]}}, hues=("single",), colors=("r",), ax=ax)
    assert not ax.texts  # nothing far: the axis is matplotlib's
    plt.close("all")


def test_every_panel_draws_an_experiment_in_its_own_colour(tmp_path, monkeypatch):
    # two panels, one without dehb/rs: with a colour cycle, dehb/dehb would take dehb/rs's
    # colour there, and the shared legend would call it random search
    from analysis import figures

    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, out, name: drawn.append(fig) or [])
    rows = []
    for env, cells in (("ant", ("dehb/rs", "dehb/dehb")), ("humanoid", ("dehb/dehb",))):
        for cell in cells:
            hpo, rpo = cell.split("/")
            for seed in (1, 2):
                for step, value in enumerate((3.0, 2.0, 1.0)):
                    rows.append(
                        {"environment": env, "algorithm": "ppo", "objective": "single",
                         "hpo": hpo, "rpo": rpo, "optimisation_seed": seed, "step": step,
                         "incumbent_value": value}
                    )  # fmt: skip
    figures.incumbent_figures(pd.DataFrame(rows), tmp_path)
    (fig,) = drawn
    colour = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            colour.setdefault(line.get_label(), set()).add(line.get_color())
    assert colour["hpo=dehb rpo=dehb (ours)"] == {figures.EXPERIMENT_COLORS["dehb", "dehb"]}
    assert colour["hpo=dehb rpo=rs"] == {figures.EXPERIMENT_COLORS["dehb", "rs"]}
    (legend,) = fig.legends
    named = {
        t.get_text(): h.get_color()
        for t, h in zip(legend.texts, legend.legend_handles, strict=True)
    }
    assert named["hpo=dehb rpo=dehb (ours)"] == figures.EXPERIMENT_COLORS["dehb", "dehb"]
    plt.close("all")


def test_the_boxplots_right_column_is_the_std_the_tables_print(tmp_path, monkeypatch):
    from analysis import figures

    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, out, name: drawn.append(fig) or [])
    df = validate(tidy_rows({("base", "base"): [[270.0, 280.0]], ("dehb", "dehb"): [[230.0, 250.0]]}, std=7.0), Source("t"))  # fmt: skip
    figures.boxplot_figures(df, tmp_path)
    right = drawn[0].axes[1]
    assert "std" in right.get_ylabel()
    drawn_y = {float(y) for line in right.get_lines() for y in line.get_ydata()}
    assert drawn_y == {7.0}  # boxes and baseline at the std, not at 100 * 7 / 240
    plt.close("all")


def _trial(trial_id, rung, value, status="ok"):
    return {
        "trial_id": trial_id,
        "config": {"x": 0.1 * trial_id},
        "bracket": 0,
        "rung": rung,
        "budget": [10, 30, 90][rung],
        "origin": "random",
        "seeds": [1, 2],
        "seed_values": [] if value is None else [value - 1.0, value + 1.0],
        "value": value,
        "fitness": value,
        "direction": "minimize",
        "cost": 2 * [10, 30, 90][rung],
        "status": status,
        "errors": [],
    }


def test_the_figures_of_one_running_sweep(tmp_path):
    import json

    lines = [_trial(0, 0, 5.0), _trial(1, 0, None, "failed"), _trial(2, 1, 3.0), _trial(3, 2, 4.0)]
    text = "".join(json.dumps(t) + "\n" for t in lines)
    (tmp_path / "trials.jsonl").write_text(text + '{"trial_id": 4, "con')  # being written
    done = run_analysis("sweep", str(tmp_path))
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "figures" / "sweep.png").stat().st_size > 10_000
    assert (tmp_path / "figures" / "sweep.pdf").is_file()
    from analysis.io import read_sweep

    trials = read_sweep(tmp_path)
    assert sorted(set(trials["trial_id"])) == [0, 1, 2, 3] and len(trials) == 8
    (tmp_path / "trials.jsonl").write_text(text.replace('"trial_id": 2', "garbage", 1) + text)
    damaged = run_analysis("sweep", str(tmp_path))
    assert damaged.returncode == 2 and "trials.jsonl, line 3: not a trial record" in damaged.stderr


def test_the_sweep_figure_holds_its_incumbent_and_says_where_failures_count():
    """Unbroken incumbent lines, each failure at the value the optimiser was told, a log
    value axis for values that span more than 10x, and a title that counts the trials."""
    from analysis.io import read_sweep
    from analysis.plots import sweep_panels, sweep_title

    failed = {**_trial(1, 0, None, "failed"), "fitness": 500.0}  # told the worst seen
    lines = [_trial(0, 0, 500.0), failed, _trial(2, 0, 40.0), _trial(3, 1, 60.0)]
    lines.append(_trial(4, 2, 30.0))
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "trials.jsonl").write_text("".join(json.dumps(t) + "\n" for t in lines))
        trials = read_sweep(Path(folder))
    fig, axes = plt.subplots(1, 3)
    sweep_panels(trials, axes)
    left, middle, _ = axes
    any_fidelity, full_budget = (line.get_ydata() for line in left.get_lines())
    np.testing.assert_array_equal(any_fidelity, [500, 500, 40, 40, 30])  # held, never a gap
    assert np.isnan(full_budget[:4]).all() and full_budget[4] == 30  # until the first full one
    crosses = [c for c in middle.collections if "failed" in c.get_label()]
    assert len(crosses) == 1 and "imputed" in crosses[0].get_label()
    np.testing.assert_array_equal(crosses[0].get_offsets(), [[1, 500.0]])
    assert all(ax.get_yscale() == "log" for ax in axes)  # 29 to 501 spans over 10x
    assert (
        sweep_title(trials, "multirun/x")
        == "multirun/x: minimize, 5 trials (1 failed or infeasible)"
    )
    plt.close(fig)


def test_the_full_budget_line_is_the_sweeps_full_budget_not_the_highest_rung_run(tmp_path):
    """A sweep whose trials all ran below its full budget draws no full-budget best; the
    full budget comes from the journal's header."""
    from analysis.io import read_sweep, sweep_full_budget
    from analysis.plots import sweep_panels

    lines = [_trial(0, 0, 50.0), _trial(1, 0, 40.0), _trial(2, 1, 45.0)]
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(t) + "\n" for t in lines))
    assert sweep_full_budget(tmp_path) is None  # no journal
    header = {"type": "header", "sweep": {"budgets": [10, 30, 90]}}
    (tmp_path / "sweeper_events.jsonl").write_text(json.dumps(header) + "\n{torn")
    assert sweep_full_budget(tmp_path) == 90
    trials = read_sweep(tmp_path)
    for full, label, expected in (
        (90, "best at full budget (90 steps): none yet", [np.nan] * 3),
        (None, "best at highest budget run (30 steps)", [np.nan, np.nan, 45.0]),
    ):
        fig, axes = plt.subplots(1, 3)
        sweep_panels(trials, axes, full)
        line = axes[0].get_lines()[1]
        assert line.get_label() == label
        np.testing.assert_array_equal(line.get_ydata(), expected)
        plt.close(fig)


def test_each_figure_says_what_it_draws_and_every_legend_colour_is_its_series(tmp_path):
    """The manifest beside each figure, on a table of the paper's size: in every incumbent
    panel each experiment is drawn in the colour the shared legend gives it, and dehb/dehb in
    one colour everywhere; the boxplots' right column is the std the tables print."""
    assert (
        main(
            ["figures", "--input", str(_paper_sized_table(tmp_path)), "--out", str(tmp_path / "f")]
        )
        == 0
    )
    pngs = sorted(p.stem for p in (tmp_path / "f").glob("*.png"))
    assert pngs == sorted(p.stem for p in (tmp_path / "f").glob("*.json") if p.stem != "quirks")
    ours = "hpo=dehb rpo=dehb (ours)"
    for algo, panels in (("ppo", 6), ("sac", 8)):
        manifest = json.loads((tmp_path / "f" / f"{algo}_incumbent_performance.json").read_text())
        legend = {entry["label"]: entry["colour"] for entry in manifest["legend"]}
        assert ours in legend and len(manifest["panels"]) == panels
        for panel in manifest["panels"]:
            lines = [s for s in panel["series"] if s["kind"] == "line" and s["label"] in legend]
            assert any(s["label"] == ours for s in lines), panel["title"]
            for series in lines:
                assert series["colour"] == legend[series["label"]], (panel["title"], series)
    boxes = json.loads((tmp_path / "f" / "ppo_boxplots_separated.json").read_text())
    right = [p for p in boxes["panels"] if p["ylabel"].startswith("std")]
    assert right and all("CV" in p["ylabel"] for p in right)  # and says the paper's name


def test_the_multi_objective_baseline_line_by_either_convention(tmp_path):
    """Stated: the median over baseline trainings of 0.5 mean + 0.5 std (landing time:
    minimised, the std counts against); the paper's: 0.5 x median mean x (1 + median std/100)."""
    from analysis.figures import baseline_value

    rows = tidy_rows({("base", "base"): [[200.0, 300.0, 400.0]]}, objective="multi")
    rows["o_goal_std"] = [10.0, 40.0, 20.0]
    runs = tidy_rows({("dehb", "dehb"): [[250.0]]}, objective="multi")
    runs["config_json"] = json.dumps({"objective": {"mean_weight": 0.5, "std_weight": 0.5}})
    table = pd.concat([rows, runs], ignore_index=True)
    stated = baseline_value(table, "ppo", "lunar", "multi", "stated")
    paper = baseline_value(table, "ppo", "lunar", "multi", "paper")
    assert stated is not None and stated[0] == pytest.approx(np.median([105, 170, 210]))
    assert paper is not None and paper[0] == pytest.approx(0.5 * 300 * (1 + 20 / 100))
    assert "0.5·mean + 0.5·std" in stated[1] and "(1 + median std/100)" in paper[1]
    _campaign_table(tmp_path)
    curves = [
        {"environment": "lunar", "algorithm": "ppo", "objective": "multi", "hpo": "dehb",
         "rpo": "dehb", "optimisation_seed": 1, "step": step, "incumbent_value": 300.0 - step}
        for step in range(3)
    ]  # fmt: skip
    pd.DataFrame(curves).to_csv(tmp_path / "incumbents.csv", index=False)
    args = ["figures", "--input", str(tmp_path), "--out", str(tmp_path / "f")]
    assert main([*args, "--baseline-convention", "paper"]) == 0
    with pytest.raises(SystemExit):
        main([*args, "--baseline-convention", "mine"])


def test_the_html_report_renders_in_a_browser_with_every_image_decoded(tmp_path):
    """A real browser opens report.html: every embedded figure decodes, the page is not blank."""
    import subprocess

    import matplotlib.image

    chromium = helpers_browser.chromium()
    evaluations = _campaign_table(tmp_path)
    assert main(["figures", "--input", str(evaluations), "--out", str(tmp_path / "f")]) == 0
    assert _tables(evaluations, tmp_path / "t", reps=20) == 0
    report = tmp_path / "report.md"
    args = ["report", "--input", str(tmp_path / "t"), "--figures", str(tmp_path / "f")]
    assert main([*args, "--out", str(report)]) == 0
    page = report.with_suffix(".html")
    # a probe copy reports how many images the browser decoded, in the DOM it dumps
    probe = tmp_path / "probe.html"
    probe.write_text(
        page.read_text()
        + "<script>addEventListener('load', () => { const all = [...document.images];"
        " document.body.dataset.decoded = all.filter(i => i.complete && i.naturalWidth > 0)"
        ".length + '/' + all.length; });</script>"
    )
    flags = [chromium, *helpers_browser.FLAGS]
    dom = subprocess.run(
        [*flags, "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert dom.returncode == 0, dom.stderr[-2000:]
    n_images = len(list((tmp_path / "f").glob("*.png")))
    assert f'data-decoded="{n_images}/{n_images}"' in dom.stdout and n_images == 2
    shot = tmp_path / "shot.png"
    done = subprocess.run(
        [*flags, f"--screenshot={shot}", "--window-size=1200,1600", page.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[:2] == (1600, 1200) and pixels.std() > 0.05  # not a blank page


PAPER_PAIRS = [
    ("lunarlander", "ppo", "minimize"),
    ("lunarlander", "sac", "minimize"),
    ("ant", "ppo", "maximize"),
    ("ant", "sac", "maximize"),
    ("humanoid", "ppo", "maximize"),
    ("humanoid", "sac", "maximize"),
    ("wipe", "sac", "maximize"),
]


BRAX_SAC = {("ant", "sac"), ("humanoid", "sac")}


def _paper_sized_table(tmp_path):
    """Every cell of the paper (7 pairs x 2 objectives x 5 experiments, no dehb/rs where the
    paper has none, Brax SAC under both reward scalings), every run with a configuration
    whose reward terms have Wipe's long names: the widest tables there are. Its incumbent
    curves beside it, as a campaign's folder holds them."""
    rng = np.random.default_rng(1)
    experiments = [("base", "dehb"), ("dehb", "base"), ("dehb", "rs"), ("dehb", "dehb")]
    config = {
        "algo": {"learning_rate": 3.1234e-4, "one_minus_gamma": 0.0123, "batch_size": 256},
        "env": {
            "reward": {
                "weights": {
                    "arm_limit_collision_penalty": -83.09,
                    "distance_th_multiplier": 2.603,
                    "excess_force_penalty_mul": 0.03087,
                }
            }
        },
    }
    parts, curves = [], []
    for env, algo, direction in PAPER_PAIRS:
        for objective in ("single", "multi"):
            # as in the paper, the multi-objective Brax and Wipe panels have no dehb/rs
            ran = [e for e in experiments if not (e == ("dehb", "rs") and objective == "multi"
                                                  and env != "lunarlander")]  # fmt: skip
            cells = {("base", "base"): [list(1000 + rng.normal(0, 10, 10))]}
            cells |= {e: [list(900 + rng.normal(0, 50, 10)) for _ in range(5)] for e in ran}
            curves += [
                {"environment": env, "algorithm": algo, "objective": objective, "hpo": hpo,
                 "rpo": rpo, "optimisation_seed": seed, "step": step,
                 "incumbent_value": 1000.0 - 10 * step - seed}
                for hpo, rpo in ran for seed in range(1, 6) for step in range(5)
            ]  # fmt: skip
            part = tidy_rows(
                cells, environment=env, algorithm=algo, objective=objective, direction=direction
            )
            part["config_json"] = json.dumps(config)
            part["scaling"] = "explicit" if (env, algo) in BRAX_SAC else pd.NA
            parts.append(part)
            if (env, algo) in BRAX_SAC:  # Table 4: the same cells under implicit scaling
                parts.append(part.assign(scaling="implicit", o_goal_mean=part["o_goal_mean"] + 5))
    path = tmp_path / "evaluations.csv"
    pd.concat(parts).to_csv(path, index=False)
    pd.DataFrame(curves).to_csv(tmp_path / "incumbents.csv", index=False)  # a campaign's folder
    return path


def _pdflatex() -> str:
    """Debian's pdflatex (`.ci/run` installs it; there the test may not skip)."""
    import os
    import shutil

    found = shutil.which("pdflatex")
    if found is None:
        if os.environ.get("HPO_RS_REQUIRE_PDFLATEX"):
            pytest.fail("HPO_RS_REQUIRE_PDFLATEX is set but no pdflatex is installed")
        pytest.skip("no pdflatex here (Debian: apt-get install texlive-latex-extra)")
    return found


def test_every_latex_table_compiles_and_fits_its_page(tmp_path):
    """Each `.tex` in a plain article with the packages its first line names: no error and no
    box more than 20 pt too wide or too high, on tables of the paper's size."""
    import subprocess

    pdflatex = _pdflatex()
    assert _tables(_paper_sized_table(tmp_path), tmp_path / "t", reps=20) == 0
    written = sorted((tmp_path / "t").glob("*.tex"))
    assert len(written) == 6  # the scaling table (Table 4) included
    for table in written:
        needs = re.match(r"% needs \\usepackage\{([^}]*)\}", table.read_text())
        assert needs, f"{table.name}: its first line names the packages it needs"
        document = tmp_path / f"doc_{table.stem}.tex"
        document.write_text(
            "\\documentclass{article}\n\\usepackage[T1]{fontenc}\n"
            f"\\usepackage{{{needs[1]}}}\n\\begin{{document}}\n\\input{{{table}}}\n"
            "\\end{document}\n"
        )
        done = subprocess.run(
            [pdflatex, "-interaction=nonstopmode", "-halt-on-error", document.name],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        log = (tmp_path / f"doc_{table.stem}.log").read_text(errors="replace")
        assert done.returncode == 0, (table.name, re.findall(r"^!.*$", log, flags=re.M))
        boxes = [float(x) for x in re.findall(r"Overfull \\[hv]box \((\d+\.?\d*)pt too", log)]
        assert all(b <= 20 for b in boxes), (table.name, boxes)


def test_the_best_configurations_read_as_the_papers_table(tmp_path):
    """One table per algorithm, parameters as rows and environments as columns, display
    names; the configuration's JSON only in the CSV."""
    assert _tables(_paper_sized_table(tmp_path), tmp_path / "t", reps=20) == 0
    md = (tmp_path / "t" / "best_configurations.md").read_text()
    assert "**PPO**" in md and "**SAC**" in md
    assert "| | LunarLander | Ant | Humanoid |\n" in md
    assert "| | LunarLander | Ant | Humanoid | Wipe |\n" in md
    rows = {line.split(" | ")[0].lstrip("| "): line for line in md.splitlines()}
    assert rows["learning rate"].count("0.0003123") == 4  # SAC's row: one per environment
    assert rows["gamma"].count("0.9877") == 4  # 1 - one_minus_gamma
    assert "arm_limit_collision_penalty" in rows and "-83.09" in rows["arm_limit_collision_penalty"]
    assert "model_kwargs" not in md and "{" not in md
    tex = (tmp_path / "t" / "best_configurations.tex").read_text()
    assert tex.count(r"\begin{table}") == 2 and r"arm\_limit\_collision\_penalty" in tex
    best = pd.read_csv(tmp_path / "t" / "best_configurations.csv")
    assert len(best) == len(PAPER_PAIRS) and best["configuration"].str.startswith("{").all()
