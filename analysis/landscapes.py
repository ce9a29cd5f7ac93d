"""The paper's landscape figures as Figure objects: the 3 x 3 grid of (hyperparameter, weight).

Drawn here, written by `analysis.figures` (the only module writing figure files).
"""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from analysis.io import LANDSCAPE_HYPERPARAMETERS, LANDSCAPE_WEIGHTS
from analysis.plots import landscape_panel, unique_handles
from analysis.tables import display_configuration

# the landscapes' axes: the protocol's names and the LunarLander PPO baseline (protocol.md 3)
LANDSCAPE_DEFAULTS = {"gamma": 0.001, "gae_lambda": 0.98, "learning_rate": 3e-4}  # 1-gamma
HP_LABELS = {
    "gamma": "discount $\\gamma$",
    "gae_lambda": "GAE $\\lambda$",
    "learning_rate": "learning rate",
}
WEIGHT_LABELS = {"tilt": "$w_{tilt}$", "distance": "$w_{dist}$", "velocity": "$w_{vel}$"}
DISPLAY_TO_HP = {"gamma": "gamma", "GAE lambda": "gae_lambda", "learning rate": "learning_rate"}


def landscape_grid(
    landscapes: dict[str, pd.DataFrame],
    cells: dict[tuple[str, str] | None, str],
    copies: dict[str, str],
    incumbents: pd.DataFrame | None,
    optimal: str,
    norm: Normalize,
) -> Figure:
    """One of the paper's 3 x 3 landscape figures (`optimal`: "weight" or "hyperparameter").

    `cells` maps (hyperparameter, weight) to the table drawn there; a table in `copies`, or
    a cell without one, is marked instead of drawn.
    """
    fig, axes = plt.subplots(3, 3, figsize=(10, 8.5), sharey=True, constrained_layout=True)
    mesh = None
    for r, weight in enumerate(LANDSCAPE_WEIGHTS):
        for c, hp in enumerate(LANDSCAPE_HYPERPARAMETERS):
            ax = axes[r][c]
            name = cells.get((hp, weight))
            if name is None or name in copies:
                why = (
                    "no data"
                    if name is None
                    else f"not released:\n{name} is a copy of\n{copies[name]}"
                )
                ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes, fontsize=8)
                ax.set_facecolor("#eeeeee")
                ax.set_xticks([])
            else:
                dots = _incumbent_points(incumbents, hp, weight)
                mesh = landscape_panel(
                    landscapes[name],
                    optimal=optimal,
                    norm=norm,
                    defaults=(LANDSCAPE_DEFAULTS[hp], 1.0),
                    incumbents=dots,
                    ax=ax,
                )
                if hp != "gae_lambda":
                    ax.set_xscale("log")
                if hp == "gamma":  # the grid holds 1 - gamma: gamma grows to the right
                    ax.invert_xaxis()
                    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{1 - x:.4g}"))
            if r == 2:
                ax.set_xlabel(HP_LABELS[hp])
            if c == 0:
                ax.set_ylabel(WEIGHT_LABELS[weight])
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, label="mean landing time (log scale)", shrink=0.6)
    fig.legend(handles=unique_handles(axes), loc="outside upper right", ncol=3)
    return fig


def _incumbent_points(
    incumbents: pd.DataFrame | None, hp: str, weight: str
) -> list[tuple[float, float]]:
    """(hyperparameter value in the grid's units, weight) of each joint optimisation's run."""
    if incumbents is None or incumbents.empty:
        return []
    column = next((d for d, h in DISPLAY_TO_HP.items() if h == hp), hp)
    if column not in incumbents or weight not in incumbents:
        return []
    x = incumbents[column].astype(float)
    if hp == "gamma":
        x = 1.0 - x  # display units hold the discount; the grid 1 - gamma
    return list(zip(x.tolist(), incumbents[weight].astype(float).tolist(), strict=True))


def landscape_incumbents(evaluations: pd.DataFrame) -> pd.DataFrame:
    """One row per joint optimisation run of LunarLander PPO (dehb/dehb): its configuration."""
    joint = evaluations[
        evaluations["environment"].isin(["lunar", "lunarlander"])
        & (evaluations["algorithm"] == "ppo")
        & (evaluations["hpo"] == "dehb")
        & (evaluations["rpo"] == "dehb")
    ]
    if joint.empty or "config_json" not in joint:
        return pd.DataFrame()
    runs = joint.drop_duplicates(["objective", "optimisation_seed"])
    rows = [display_configuration(json.loads(t)) for t in runs["config_json"].dropna() if t]
    return pd.DataFrame(rows)
