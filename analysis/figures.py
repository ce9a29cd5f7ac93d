"""The figure pipeline: tidy tables in, PNG and PDF files out (the only module writing figures)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from analysis.aggregate import run_label, with_baselines_per_objective
from analysis.figure_manifest import figure_manifest
from analysis.files import write_atomic
from analysis.landscapes import landscape_cell, landscape_grid
from analysis.plots import (
    BASELINE_COLOR,
    grouped_boxplot,
    incumbent_curves,
    landscape_means,
    landscape_panel,
    sweep_panels,
    sweep_title,
    unique_handles,
)
from analysis.schema import EXPERIMENT_ORDER, OBJECTIVES, display, environment_rank

HUE_COLORS = ("#7b2352", "#e3694a")  # single, multi objective (the paper's palette)
# one colour per experiment in every panel: matplotlib's cycle would give each panel's first
# cell the first colour, and a shared legend would name the wrong experiment
EXPERIMENT_COLORS = dict(
    zip(EXPERIMENT_ORDER, ("#555555", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"), strict=True)
)
DPI = 200


def _save(fig: Figure, out: Path, name: str) -> list[Path]:
    """A figure as vector PDF and 200-dpi PNG, and what it draws (`figure_manifest`) as JSON."""
    paths = []
    for suffix in ("png", "pdf"):
        path = out / f"{name}.{suffix}"
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
        paths.append(path)
    manifest = out / f"{name}.json"
    write_atomic(manifest, json.dumps(figure_manifest(fig), indent=1))
    plt.close(fig)
    return [*paths, manifest]


def _environments(df: pd.DataFrame) -> list[str]:
    """The environments present, in the paper's row order."""
    return sorted(set(df["environment"]), key=lambda e: (environment_rank(e), e))


def _experiment_label(hpo: str, rpo: str, sep: str = "\n") -> str:
    """The paper's experiment label: `hpo=dehb rpo=dehb (ours)`, one part per line in ticks."""
    ours = (hpo, rpo) == ("dehb", "dehb")
    return sep.join([f"hpo={hpo}", f"rpo={rpo}", *(["(ours)"] if ours else [])])


def _direction_word(direction: str) -> str:
    return "minimise" if direction == "minimize" else "maximise"


def boxplot_figures(df: pd.DataFrame, out: Path) -> list[Path]:
    """Per algorithm, the paper's Figures 2/3 and 9/10.

    `<algo>_boxplots_aggregated`: every evaluation training; `<algo>_boxplots_separated`: one
    point per optimisation run (its median). Rows: environments (the direction in the
    title); columns: the task objective and its std over each training's episodes (what
    the paper's "CV [%]" panels and the tables' parentheses show; the true coefficient of
    variation is the tables' `median_cv_percent`); single and multi objective as two hues;
    the baseline's median as a red line (it never competes, so it is not a box).
    """
    rows = with_baselines_per_objective(df).assign(run=lambda d: run_label(d))
    paths: list[Path] = []
    for algo in sorted(rows["algorithm"].unique()):
        mine = rows[rows["algorithm"] == algo]
        envs = _environments(mine)
        for kind in ("aggregated", "separated"):
            fig, axes = plt.subplots(
                len(envs), 2, figsize=(10, 3.6 * len(envs)), squeeze=False, constrained_layout=True
            )
            for (left, right), env in zip(axes, envs, strict=True):
                column = mine[mine["environment"] == env]
                base = column[(column["hpo"] == "base") & (column["rpo"] == "base")]
                for ax, metric, label in (
                    (left, "o_goal_mean", "task objective"),
                    (right, "o_goal_std", "std of the task objective\n(the paper: CV [%])"),
                ):
                    values: dict[str, dict[str, np.ndarray]] = {}
                    for hpo, rpo in EXPERIMENT_ORDER[1:]:
                        cell = column[(column["hpo"] == hpo) & (column["rpo"] == rpo)]
                        for objective, part in cell.groupby("objective"):
                            points = (
                                part.groupby("run")[metric].median()
                                if kind == "separated"
                                else part[metric]
                            )
                            values.setdefault(_experiment_label(hpo, rpo), {})[str(objective)] = (
                                points.to_numpy()
                            )
                    baseline = float(base[metric].median()) if len(base) else None
                    grouped_boxplot(
                        values, hues=OBJECTIVES, colors=HUE_COLORS, baseline=baseline, ax=ax
                    )
                    ax.set_ylabel(label)
                direction = str(column["direction"].iloc[0])
                left.set_title(
                    f"{display(env)} ({_direction_word(direction)}):", loc="left", fontweight="bold"
                )
            for ax in axes[-1]:
                ax.set_xlabel("experiment")
            handles: list[Artist] = [
                Patch(facecolor=c, edgecolor="black", label=display(o).capitalize())
                for o, c in zip(OBJECTIVES, HUE_COLORS, strict=True)
            ]
            handles.append(Line2D([], [], color=BASELINE_COLOR, label="Baseline"))
            fig.legend(handles=handles, loc="outside upper right")
            paths += _save(fig, out, f"{algo}_boxplots_{kind}")
    return paths


# how a multi-objective baseline line is drawn: the stated scalarisation (ours), or the paper's
BASELINE_CONVENTIONS = ("stated", "paper")


def _objective_value(rows: pd.DataFrame, objective: str, weights: tuple[float, float]) -> pd.Series:
    """Each training's objective value: o_goal's mean, or the multi objective's scalarisation.

    A series, one value per training; the paper's convention is one value for the cell, so
    it is `baseline_value`'s.
    """
    if objective == "single":
        return rows["o_goal_mean"]
    sign = rows["direction"].map({"minimize": 1.0, "maximize": -1.0})
    return weights[0] * rows["o_goal_mean"] + sign * weights[1] * rows["o_goal_std"]


def _multi_weights(rows: pd.DataFrame) -> tuple[float, float] | None:
    """The (mean, std) weights the optimisations of a multi-objective cell ran with.

    Ours: `objective.mean_weight / std_weight` of the config; the published rows:
    `return_weight / stability_weight` (0.5 / 0.5). None where no row says.
    """
    for text in rows.get("config_json", pd.Series(dtype=object)).dropna():
        config = json.loads(text) if text else {}
        objective = config.get("objective", {})
        if "mean_weight" in objective:
            return float(objective["mean_weight"]), float(objective.get("std_weight", 0.0))
        if config.get("stability_weight") not in (None, 0):
            return abs(float(config["return_weight"])), abs(float(config["stability_weight"]))
    return None


def incumbent_figures(
    incumbents: pd.DataFrame,
    out: Path,
    evaluations: pd.DataFrame | None = None,
    baseline_convention: str = "stated",
) -> list[Path]:
    """Per algorithm, the paper's incumbent figure: objectives (rows) x environments (columns).

    Median incumbent per optimisation step over runs with a min/max band, per experiment;
    the baseline's median objective value dashed (from `evaluations`, where given; a
    multi-objective one by `baseline_convention`), its formula in the panel; one legend.
    """
    paths: list[Path] = []
    for algo in sorted(incumbents["algorithm"].unique()):
        mine = incumbents[incumbents["algorithm"] == algo]
        envs = _environments(mine)
        objectives = [o for o in OBJECTIVES if (mine["objective"] == o).any()]
        fig, axes = plt.subplots(
            len(objectives),
            len(envs),
            figsize=(4 * len(envs), 3 * len(objectives)),
            squeeze=False,
            constrained_layout=True,
        )
        for r, objective in enumerate(objectives):
            for c, env in enumerate(envs):
                ax = axes[r][c]
                column = mine[(mine["environment"] == env) & (mine["objective"] == objective)]
                curves = {
                    _experiment_label(h, rr, " "): [
                        g.sort_values("step")["incumbent_value"].to_numpy()
                        for _, g in cell.groupby("optimisation_seed")
                    ]
                    for (h, rr), cell in sorted(
                        column.groupby(["hpo", "rpo"]), key=lambda kv: EXPERIMENT_ORDER.index(kv[0])
                    )
                }
                found = baseline_value(evaluations, algo, env, objective, baseline_convention)
                baseline = found[0] if found else None
                if found:
                    ax.text(0.01, 0.01, found[1], transform=ax.transAxes, fontsize="x-small")
                if curves:
                    colors = {
                        _experiment_label(h, rr, " "): EXPERIMENT_COLORS[h, rr]
                        for h, rr in EXPERIMENT_ORDER
                    }
                    incumbent_curves(curves, baseline=baseline, legend=False, colors=colors, ax=ax)
                if r == 0:
                    direction = _direction(evaluations, mine, env)
                    title = f"{algo.upper()} {display(env)}"
                    ax.set_title(
                        title + (f" ({_direction_word(direction)}):" if direction else ":"),
                        fontweight="bold",
                    )
                if c == 0:
                    ax.set_ylabel(f"incumbent performance\n{display(objective)}")
                if r < len(objectives) - 1:
                    ax.set_xlabel("")
        fig.legend(handles=unique_handles(axes), loc="outside lower center", ncol=3)
        paths += _save(fig, out, f"{algo}_incumbent_performance")
    return paths


def _direction(evaluations: pd.DataFrame | None, incumbents: pd.DataFrame, env: str) -> str | None:
    for table in (evaluations, incumbents):
        if table is not None and "direction" in table and (table["environment"] == env).any():
            return str(table.loc[table["environment"] == env, "direction"].iloc[0])
    return None


def baseline_value(
    evaluations: pd.DataFrame | None,
    algo: str,
    env: str,
    objective: str,
    convention: str = "stated",
) -> tuple[float, str] | None:
    """The baseline's median objective value in a cell, and how it was computed.

    None without evaluations. A multi-objective baseline is, by default, the stated
    scalarisation of each baseline training, w_mean * mean -/+ w_std * std (the std against
    the direction); `convention` "paper" draws the paper's line, computed from the
    baseline's table cell as w_mean * median mean * (1 -/+ median std / 100), the std read
    as a percentage, which puts it elsewhere (PPO Ant multi: 2854, as the paper prints, by
    this rule; 3384 by the stated one). Said in the panel.
    """
    if evaluations is None:
        return None
    pair = evaluations[(evaluations["algorithm"] == algo) & (evaluations["environment"] == env)]
    base = pair[(pair["hpo"] == "base") & (pair["rpo"] == "base")]
    if base.empty:
        return None
    weights = (1.0, 0.0)
    if objective == "multi":
        found = _multi_weights(pair[(pair["objective"] == "multi") & (pair["hpo"] != "base")])
        if found is None:
            return None
        weights = found
    value = float(_objective_value(base, objective, weights).median())
    if objective != "multi":
        return value, "baseline: median o_goal of its trainings"
    minimize = str(base["direction"].iloc[0]) == "minimize"
    sign = "+" if minimize else "-"
    if convention == "paper":
        mean, std = float(base["o_goal_mean"].median()), float(base["o_goal_std"].median())
        value = weights[0] * mean * (1 + (1 if minimize else -1) * std / 100)
        formula = f"{weights[0]:g}·median mean·(1 {sign} median std/100)"
        return value, f"baseline (the paper's): {formula}"
    return value, f"baseline: median of {weights[0]:g}·mean {sign} {weights[1]:g}·std"


def landscape_figures(
    landscapes: dict[str, pd.DataFrame],
    out: Path,
    *,
    copies: dict[str, str] | None = None,
    incumbents: pd.DataFrame | None = None,
    baseline: pd.DataFrame | None = None,
) -> list[Path]:
    """The paper's landscape figures: `landscape_rewmin` and `landscape_algmin`, 3 x 3 grids.

    Rows: the tilt, distance and velocity weights; columns: the discount gamma (the grids
    hold 1 - gamma: drawn on its log scale, labelled as gamma), GAE lambda and the learning
    rate. Colour: the mean landing time over seeds on one log scale for all panels; blue:
    the optimal weight per hyperparameter value (rewmin) or the optimal hyperparameter per
    weight (algmin); yellow: the baseline's values (`baseline`); black dots: the joint
    optimisations' configurations (`incumbents`; both `landscapes.landscape_configurations`).
    A table in `copies` (name -> the table it duplicates) is no data of its
    own: its panel says so and is not drawn. Other tables are drawn one per file.
    """
    copies = copies or {}
    cells = {landscape_cell(n): n for n in landscapes}
    cells.pop(None, None)
    paths: list[Path] = []
    if cells:
        norm = _log_norm(
            [landscape_means(landscapes[n]) for n in cells.values() if n not in copies]
        )
        for optimal, name in (
            ("weight", "landscape_rewmin"),
            ("hyperparameter", "landscape_algmin"),
        ):
            paths += _save(
                landscape_grid(landscapes, cells, copies, incumbents, baseline, optimal, norm),
                out,
                name,
            )
    for name, grid in sorted(landscapes.items()):
        if name in cells.values():
            continue
        fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
        mesh = landscape_panel(
            grid, optimal="weight", norm=_log_norm([landscape_means(grid)]), ax=ax
        )
        fig.colorbar(mesh, ax=ax, label="mean o_goal")
        ax.set(
            title=name,
            xlabel=str(grid["hyperparameter"].iloc[0]),
            ylabel=str(grid["weight"].iloc[0]),
        )
        paths += _save(fig, out, f"landscape_{name}")
    return paths


def _log_norm(means: list[pd.DataFrame]) -> LogNorm:
    """One log colour scale over every panel's mean values."""
    low = min(float(np.nanmin(m.to_numpy())) for m in means)
    high = max(float(np.nanmax(m.to_numpy())) for m in means)
    return LogNorm(vmin=max(low, 1e-9), vmax=high)


def sweep_figures(
    trials: pd.DataFrame,
    out: Path,
    name: str = "sweep",
    folder: str = "",
    full_budget: int | None = None,
) -> list[Path]:
    """One sweep at a glance, for a user watching it run (`analysis.plots.sweep_panels`).

    Titled with the sweep's folder, its direction and how many trials finished or failed.
    """
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), constrained_layout=True)
    sweep_panels(trials, axes, full_budget)
    fig.suptitle(sweep_title(trials, folder))
    return _save(fig, out, name)
