"""The figure pipeline: tidy tables in, PNG and PDF files out (the only module writing figures)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.figure import Figure

from analysis.aggregate import run_label, with_baselines_per_objective
from analysis.plots import cell_boxplot, incumbent_curves, landscape_heatmap
from analysis.schema import EXPERIMENT_ORDER, OBJECTIVES

LOG_SCALE_HYPERPARAMETERS = ("gamma", "learning_rate", "learning-rate")


def _save(fig: Figure, out: Path, name: str) -> list[Path]:
    paths = []
    for suffix in ("png", "pdf"):
        path = out / f"{name}.{suffix}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    plt.close(fig)
    return paths


def _columns(df: pd.DataFrame, algo: str) -> list[tuple[str, str]]:
    envs = sorted(df.loc[df["algorithm"] == algo, "environment"].unique())
    return [
        (env, obj)
        for env in envs
        for obj in OBJECTIVES
        if ((df["algorithm"] == algo) & (df["environment"] == env) & (df["objective"] == obj)).any()
    ]


def boxplot_figures(df: pd.DataFrame, out: Path) -> list[Path]:
    """Per algorithm: run medians and pooled trainings per cell, one panel per (env, objective)."""
    rows = with_baselines_per_objective(df).assign(run=lambda d: run_label(d))
    paths: list[Path] = []
    for algo in sorted(rows["algorithm"].unique()):
        columns = _columns(rows, algo)
        for kind in ("runs", "pooled"):
            fig, axes = plt.subplots(
                1, len(columns), figsize=(3.2 * len(columns), 3.6), squeeze=False
            )
            for ax, (env, objective) in zip(axes[0], columns, strict=True):
                column = rows[
                    (rows["algorithm"] == algo)
                    & (rows["environment"] == env)
                    & (rows["objective"] == objective)
                ]
                values, baseline = {}, None
                for hpo, rpo in EXPERIMENT_ORDER:
                    cell = column[(column["hpo"] == hpo) & (column["rpo"] == rpo)]
                    if cell.empty:
                        continue
                    if (hpo, rpo) == ("base", "base"):
                        baseline = float(cell["o_goal_mean"].median())
                        continue
                    values[f"{hpo}/{rpo}"] = (
                        cell.groupby("run")["o_goal_mean"].median()
                        if kind == "runs"
                        else cell["o_goal_mean"]
                    ).to_numpy()
                cell_boxplot(values, baseline=baseline, title=f"{env} {objective}", ax=ax)
            fig.suptitle(
                f"{algo.upper()}: "
                + (
                    "median of each optimisation run"
                    if kind == "runs"
                    else "all evaluation trainings"
                )
            )
            paths += _save(fig, out, f"{algo}_boxplots_{kind}")
    return paths


def incumbent_figures(incumbents: pd.DataFrame, out: Path) -> list[Path]:
    """Per algorithm: median incumbent curves with min/max bands, one panel per (env, objective)."""
    paths: list[Path] = []
    for algo in sorted(incumbents["algorithm"].unique()):
        columns = _columns(incumbents, algo)
        fig, axes = plt.subplots(1, len(columns), figsize=(3.6 * len(columns), 3.4), squeeze=False)
        for ax, (env, objective) in zip(axes[0], columns, strict=True):
            column = incumbents[
                (incumbents["algorithm"] == algo)
                & (incumbents["environment"] == env)
                & (incumbents["objective"] == objective)
            ]
            curves = {
                f"{h}/{r}": [
                    g.sort_values("step")["incumbent_value"].to_numpy()
                    for _, g in cell.groupby("optimisation_seed")
                ]
                for (h, r), cell in column.groupby(["hpo", "rpo"], sort=True)
            }
            incumbent_curves(curves, title=f"{env} {objective}", ax=ax)
        paths += _save(fig, out, f"{algo}_incumbent_performance")
    return paths


def landscape_figures(landscapes: dict[str, pd.DataFrame], out: Path) -> list[Path]:
    """One heatmap per landscape grid (LunarLander PPO: landing time, minimised)."""
    paths: list[Path] = []
    for name, grid in sorted(landscapes.items()):
        fig, ax = plt.subplots(figsize=(5, 4))
        landscape_heatmap(
            grid, log_hp=str(grid["hyperparameter"].iloc[0]) in LOG_SCALE_HYPERPARAMETERS, ax=ax
        )
        ax.set_title(name)
        paths += _save(fig, out, f"landscape_{name}")
    return paths


def sweep_figures(trials: pd.DataFrame, out: Path, name: str = "sweep") -> list[Path]:
    """One sweep at a glance, for a user watching it run.

    The incumbent over env steps, every trial's value per rung, the spread of its seeds.
    """
    out.mkdir(parents=True, exist_ok=True)
    per_trial = trials.drop_duplicates("trial_id").reset_index(drop=True)
    maximize = per_trial["direction"].iloc[0] == "maximize"
    spent = per_trial["cost"].cumsum()
    fig, (left, middle, right) = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    top = per_trial["rung"].max()
    for label, mask in (
        ("any fidelity", per_trial["status"] == "ok"),
        ("full budget", (per_trial["status"] == "ok") & (per_trial["rung"] == top)),
    ):
        values = per_trial["value"].where(mask)
        best = values.cummax() if maximize else values.cummin()
        left.step(spent, best, where="post", marker="o", markersize=3, label=f"best at {label}")
    left.set(xlabel="env steps spent (seeds counted)", ylabel="value", title="incumbent")
    left.legend()
    for rung, group in per_trial.groupby("rung"):
        ok = group[group["status"] == "ok"]
        middle.scatter(
            ok["trial_id"],
            ok["value"],
            s=12,
            label=f"rung {rung} ({group['budget'].iloc[0]:,} steps)",
        )
    failed = per_trial[per_trial["status"] != "ok"]
    if len(failed):
        middle.scatter(
            failed["trial_id"],
            failed["value"],
            marker="x",
            color="black",
            label="failed / infeasible",
        )
    middle.set(xlabel="trial", ylabel="value (mean over seeds)", title="every trial, by rung")
    middle.legend(fontsize="small")
    spread = (
        trials.dropna(subset=["seed_value"])
        .groupby("trial_id")["seed_value"]
        .agg(["min", "max", "mean"])
    )
    right.vlines(spread.index, spread["min"], spread["max"], linewidth=1.0, color="grey")
    right.scatter(spread.index, spread["mean"], s=8, color="black", label="mean")
    right.set(xlabel="trial", ylabel="value per seed (min to max)", title="seed spread")
    right.legend()
    return _save(fig, out, name)
