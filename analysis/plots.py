"""Plot functions: data in, an `Axes` out. None of them writes a file (see figures.py)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.axes import Axes

BASELINE_COLOR = "red"


def _axes(ax: Axes | None) -> Axes:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def cell_boxplot(
    values: Mapping[str, npt.ArrayLike],
    *,
    baseline: float | None = None,
    title: str = "",
    ax: Axes | None = None,
) -> Axes:
    """Boxplots of per-cell values (run medians or pooled trainings), baseline median in red."""
    ax = _axes(ax)
    labels = list(values)
    ax.boxplot([np.asarray(values[k], dtype=float) for k in labels], tick_labels=labels)
    if baseline is not None:
        ax.axhline(baseline, color=BASELINE_COLOR, linewidth=1.0, label="baseline median")
    ax.set_title(title)
    ax.tick_params(axis="x", labelrotation=45)
    return ax


def incumbent_curves(
    curves: Mapping[str, Sequence[npt.ArrayLike]], *, title: str = "", ax: Axes | None = None
) -> Axes:
    """Median incumbent value per optimisation step over runs, with a min/max band, per cell."""
    ax = _axes(ax)
    for label, runs in curves.items():
        arrays = [np.asarray(r, dtype=float) for r in runs]
        length = min(a.size for a in arrays)
        stacked = np.stack([a[:length] for a in arrays])
        steps = np.arange(length)
        (line,) = ax.plot(steps, np.median(stacked, axis=0), label=label)
        ax.fill_between(
            steps, stacked.min(axis=0), stacked.max(axis=0), color=line.get_color(), alpha=0.2
        )
    ax.set_title(title)
    ax.set_xlabel("optimisation step")
    ax.legend(fontsize="small")
    return ax


def landscape_heatmap(
    grid: pd.DataFrame, *, log_hp: bool, minimize: bool = True, ax: Axes | None = None
) -> Axes:
    """Median o_goal over seeds on the (hyperparameter, weight) grid.

    The best weight per hyperparameter value is drawn as a white line.
    """
    ax = _axes(ax)
    medians = grid.groupby(["weight_value", "hp_value"])["o_goal"].median().unstack("hp_value")
    hp, weights = medians.columns.to_numpy(), medians.index.to_numpy()
    mesh = ax.pcolormesh(
        hp,
        weights,
        medians.to_numpy(),
        shading="nearest",
        cmap="viridis_r" if minimize else "viridis",
    )
    ax.figure.colorbar(mesh, ax=ax, label="median o_goal")
    best = medians.idxmin(axis=0) if minimize else medians.idxmax(axis=0)
    ax.plot(hp, best.to_numpy(), color="white", linewidth=1.0, label="best weight")
    if log_hp:
        ax.set_xscale("log")
    ax.set_xlabel(str(grid["hyperparameter"].iloc[0]))
    ax.set_ylabel(str(grid["weight"].iloc[0]))
    return ax
