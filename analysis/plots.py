"""Plot functions: data in, an `Axes` out. None of them writes a file (see figures.py)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.colors import Normalize

BASELINE_COLOR = "red"


def _axes(ax: Axes | None) -> Axes:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def grouped_boxplot(
    values: Mapping[str, Mapping[str, npt.ArrayLike]],
    *,
    hues: Sequence[str],
    colors: Sequence[str],
    baseline: float | None = None,
    ax: Axes | None = None,
) -> Axes:
    """Boxplots per group (x) and hue side by side; the baseline as a red horizontal line.

    `values[group][hue]` are the points of one box; a missing hue leaves its place empty.
    Points far outside the boxes (beyond 3 IQR of all the panel's points) would flatten every
    box: the axis stops there, and a note in the panel says how many points lie beyond it.
    """
    ax = _axes(ax)
    pooled = np.concatenate(
        [np.asarray(v, dtype=float).ravel() for hues_ in values.values() for v in hues_.values()]
        or [np.empty(0)]
    )
    width = 0.8 / len(hues)
    for g, group in enumerate(values):
        for h, hue in enumerate(hues):
            if hue not in values[group]:
                continue
            box = ax.boxplot(
                [np.asarray(values[group][hue], dtype=float)],
                positions=[g - 0.4 + width * (h + 0.5)],
                widths=width * 0.9,
                patch_artist=True,
                flierprops={"marker": "o", "markersize": 3, "markerfacecolor": "none"},
                medianprops={"color": "black", "linewidth": 0.8},
            )
            box["boxes"][0].set_facecolor(colors[h])
    if baseline is not None:
        ax.axhline(baseline, color=BASELINE_COLOR, linewidth=1.0, label="baseline")
    ax.set_xticks(range(len(values)), list(values), fontsize="small")
    ax.set_xlim(-0.6, len(values) - 0.4)
    _clip_far_points(ax, pooled, baseline)
    return ax


def _clip_far_points(ax: Axes, points: npt.NDArray[np.float64], baseline: float | None) -> None:
    """Stop the y axis 3 IQR beyond the quartiles, saying how many points lie past it."""
    finite = points[np.isfinite(points)]
    if finite.size < 4:
        return
    q1, q3 = np.percentile(finite, [25, 75])
    reach = 3.0 * (q3 - q1)
    low, high = q1 - reach, q3 + reach
    if baseline is not None:
        low, high = min(low, baseline), max(high, baseline)
    beyond = finite[(finite < low) | (finite > high)]
    if reach == 0 or beyond.size == 0:
        return
    pad = 0.05 * (high - low)
    ax.set_ylim(max(low, finite.min()) - pad, min(high, finite.max()) + pad)
    ax.text(
        0.99,
        0.98,
        f"{beyond.size} point(s) beyond the axis ({', '.join(f'{v:.4g}' for v in beyond[:3])}"
        + (", ..." if beyond.size > 3 else "")
        + ")",
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize="x-small",
    )


def incumbent_curves(
    curves: Mapping[str, Sequence[npt.ArrayLike]],
    *,
    title: str = "",
    baseline: float | None = None,
    legend: bool = True,
    colors: Mapping[str, str] | None = None,
    ax: Axes | None = None,
) -> Axes:
    """Median incumbent value per optimisation step over runs, with a min/max band, per cell.

    The baseline (its median value) is a dashed black line. `colors[label]` fixes a cell's
    colour, so that panels holding different cells agree with one shared legend.
    """
    ax = _axes(ax)
    for label, runs in curves.items():
        arrays = [np.asarray(r, dtype=float) for r in runs]
        length = min(a.size for a in arrays)
        stacked = np.stack([a[:length] for a in arrays])
        steps = np.arange(length)
        color = (colors or {}).get(label)
        (line,) = ax.plot(steps, np.median(stacked, axis=0), label=label, color=color)
        ax.fill_between(
            steps, stacked.min(axis=0), stacked.max(axis=0), color=line.get_color(), alpha=0.2
        )
    if baseline is not None:
        ax.axhline(baseline, color="black", linestyle="--", linewidth=1.0, label="baseline")
    ax.set_title(title)
    ax.set_xlabel("optimisation step")
    if legend:
        ax.legend(fontsize="small")
    return ax


def landscape_means(grid: pd.DataFrame) -> pd.DataFrame:
    """The mean o_goal over seeds per grid point: weights (rows) x hyperparameter values."""
    return grid.groupby(["weight_value", "hp_value"])["o_goal"].mean().unstack("hp_value")


def landscape_panel(
    grid: pd.DataFrame,
    *,
    optimal: str,
    norm: Normalize,
    defaults: tuple[float, float] | None = None,
    incumbents: Sequence[tuple[float, float]] = (),
    minimize: bool = True,
    ax: Axes | None = None,
) -> Any:
    """The mean o_goal over seeds on the (hyperparameter, weight) grid, on a shared colour norm.

    `optimal`: "weight" draws the best weight per hyperparameter value (the paper's rewmin:
    hyperparameter along x, weight along y), "hyperparameter" the best hyperparameter value
    per weight (algmin, transposed as the paper draws it: weight along x, hyperparameter
    along y); either way the optimum is traced along y over x. `defaults` the baseline's
    (hyperparameter, weight) as dashed yellow lines; `incumbents` the joint optimisations'
    configurations as black dots. Returns the colour mesh (for a colorbar).
    """
    ax = _axes(ax)
    means = landscape_means(grid)
    hp, weights = means.columns.to_numpy(), means.index.to_numpy()
    transposed = optimal == "hyperparameter"
    x, y, values = (weights, hp, means.to_numpy().T) if transposed else (hp, weights, means)
    mesh = ax.pcolormesh(
        x,
        y,
        np.asarray(values),
        shading="nearest",
        cmap="magma_r" if minimize else "magma",
        norm=norm,
        rasterized=True,  # one image in a PDF: vector quads show white seams, weigh 1.4 MB
    )
    best = _optimum(means, axis=1 if transposed else 0, minimize=minimize)
    ax.plot(
        x,
        best.to_numpy(),
        color="blue",
        marker=".",
        markersize=3,
        linewidth=1.0,
        label=f"optimal {'hyperparameter' if transposed else 'reward weight'}",
    )
    if defaults is not None:
        along_x, along_y = defaults[::-1] if transposed else defaults
        ax.axvline(along_x, color="yellow", linestyle="--", linewidth=1.0, label="baseline value")
        ax.axhline(along_y, color="yellow", linestyle="--", linewidth=1.0)
    if incumbents:
        first, second = zip(*incumbents, strict=True)
        dots = (second, first) if transposed else (first, second)
        ax.scatter(*dots, color="black", s=8, zorder=3, label="optimisation incumbent")
    return mesh


def _optimum(means: pd.DataFrame, axis: Literal[0, 1], minimize: bool) -> pd.Series:
    """The best grid value along `axis` per line; NaN where the line has none.

    None: every value the same, as when every training there failed at the failure value,
    or none ran.
    """
    best = means.idxmin(axis=axis) if minimize else means.idxmax(axis=axis)
    flat = means.nunique(axis=axis, dropna=True) <= 1
    return best.astype(float).where(~flat)


def unique_handles(axes: Any) -> list[Any]:
    """One legend entry per label over all panels (a figure's shared legend)."""
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    return list(handles.values())


def sweep_panels(
    trials: pd.DataFrame, axes: Sequence[Axes], full_budget: int | None = None
) -> None:
    """One sweep on three axes: the incumbent over env steps, every trial by rung, seed spread.

    The incumbent lines hold their value between improvements; a failed or infeasible trial
    is drawn where the optimiser saw it (the imputed value it was told: the worst seen); the
    value axes are logarithmic where the values are positive and span more than 10x. The
    second line is the best at `full_budget` (the sweep's, from its journal), empty until a
    trial reaches it; without it, the best at the highest budget run, labelled so.
    """
    per_trial = trials.drop_duplicates("trial_id").reset_index(drop=True)
    maximize = per_trial["direction"].iloc[0] == "maximize"
    spent = per_trial["cost"].cumsum()
    left, middle, right = axes
    top = int(per_trial["budget"].max()) if full_budget is None else full_budget
    reached = per_trial["budget"] == top
    top_label = (
        f"highest budget run ({top:,} steps)"
        if full_budget is None
        else f"full budget ({top:,} steps)" + ("" if reached.any() else ": none yet")
    )
    for label, mask in (
        ("any fidelity", per_trial["status"] == "ok"),
        (top_label, (per_trial["status"] == "ok") & reached),
    ):
        values = per_trial["value"].where(mask).astype(float)
        best = (values.cummax() if maximize else values.cummin()).ffill()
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
        told = (-1.0 if maximize else 1.0) * pd.to_numeric(failed["fitness"], errors="coerce")
        middle.scatter(
            failed["trial_id"],
            told,
            marker="x",
            color="black",
            label=f"failed / infeasible ({len(failed)}), at the value imputed",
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
    shown = pd.to_numeric(trials["seed_value"], errors="coerce").dropna()
    shown = pd.concat([shown, pd.to_numeric(per_trial["value"], errors="coerce").dropna()])
    if len(shown) and shown.min() > 0 and shown.max() > 10 * shown.min():
        for ax in axes:
            ax.set_yscale("log")


def sweep_title(trials: pd.DataFrame, folder: str = "") -> str:
    """`<folder>: minimize, 13 trials (1 failed or infeasible)`."""
    per_trial = trials.drop_duplicates("trial_id")
    failed = int((per_trial["status"] != "ok").sum())
    head = f"{folder}: " if folder else ""
    return (
        f"{head}{per_trial['direction'].iloc[0]}, {len(per_trial)} trials "
        f"({failed} failed or infeasible)"
    )
