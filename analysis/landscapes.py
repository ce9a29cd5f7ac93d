"""The landscapes' 3 x 3 grid of (hyperparameter, weight).

Which table is which cell, which table is a copy, and the paper's landscape figures as
Figure objects (written by `analysis.figures`, the only module writing figure files).
"""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from analysis.configurations import display_configuration
from analysis.io import LANDSCAPE_COLUMNS
from analysis.plots import landscape_panel, unique_handles
from analysis.schema import display

LANDSCAPE_HYPERPARAMETERS = ("gamma", "gae_lambda", "learning_rate")
LANDSCAPE_WEIGHTS = ("tilt", "distance", "velocity")  # the paper's row order
_WEIGHT_ALIASES = {"angle": "tilt", "tilting": "tilt", "dist": "distance", "vel": "velocity"}


def landscape_cell(name: str) -> tuple[str, str] | None:
    """(hyperparameter, weight) of a landscape table from its name, in either dialect.

    Ours: `gamma_distance`; the published: `gamma_distance-weight`, `gae-lambda_angle_weight`
    (names mix `_` and `-`; the angle weight is protocol.md's tilt). None: not a grid of the
    study's 3 x 3.
    """
    text = name.replace("-", "_")
    for hp in LANDSCAPE_HYPERPARAMETERS:
        if text.startswith(hp + "_"):
            weight = text[len(hp) + 1 :].removesuffix("_weight").removesuffix("_rew")
            weight = _WEIGHT_ALIASES.get(weight, weight)
            return (hp, weight) if weight in LANDSCAPE_WEIGHTS else None
    return None


def landscape_copies(paths: list[Path]) -> dict[str, str]:
    """Landscape tables that are byte copies of another: copy -> original (by name).

    Of identical files the original is the one whose name agrees with its own header (the
    published `learning-rate_angle-weight.csv` holds `learning_rate,distance_rew_weight`: a
    copy of learning-rate x distance; the learning-rate x tilt landscape was not released).
    A copy is no landscape of its own.
    """
    groups: dict[str, list[Path]] = {}
    for path in sorted(paths):
        groups.setdefault(hashlib.sha256(path.read_bytes()).hexdigest(), []).append(path)
    copies = {}
    for same in groups.values():
        agrees = [p for p in same if landscape_cell(p.stem) == _header_cell(p)]
        original = (agrees or same)[0]
        copies.update({p.stem: original.stem for p in same if p != original})
    return copies


def _header_cell(path: Path) -> tuple[str, str] | None:
    """The (hyperparameter, weight) a published table's header names (ours: its rows)."""
    with path.open() as handle:
        header = handle.readline().strip().split(",")
        first = handle.readline().strip().split(",")
    if tuple(header) == LANDSCAPE_COLUMNS and len(first) >= 2:
        return landscape_cell(f"{first[0]}_{first[1]}")
    return landscape_cell(f"{header[0]}_{header[1]}") if len(header) >= 2 else None


# the landscapes' axes, and each hyperparameter's name in `display_configuration`
HP_LABELS = {
    "gamma": "discount $\\gamma$",
    "gae_lambda": "GAE $\\lambda$",
    "learning_rate": "learning rate",
}
WEIGHT_LABELS = {"tilt": "$w_{tilt}$", "distance": "$w_{dist}$", "velocity": "$w_{vel}$"}
HP_DISPLAY = {"gamma": "gamma", "gae_lambda": "GAE lambda", "learning_rate": "learning rate"}


def landscape_grid(
    landscapes: dict[str, pd.DataFrame],
    cells: dict[tuple[str, str] | None, str],
    copies: dict[str, str],
    incumbents: pd.DataFrame | None,
    baseline: pd.DataFrame | None,
    optimal: str,
    norm: Normalize,
) -> Figure:
    """One of the paper's 3 x 3 landscape figures (`optimal`: "weight" or "hyperparameter").

    rewmin ("weight"): rows the weights, columns the hyperparameters along x; algmin
    ("hyperparameter"): transposed as the paper draws it, rows the hyperparameters along y,
    columns the weights along x.

    `cells` maps (hyperparameter, weight) to the table drawn there; a table in `copies`, or
    a cell without one, is marked instead of drawn. `incumbents` and `baseline` are
    configurations in display names (`landscape_configurations`): dots, and dashed lines.
    """
    transposed = optimal == "hyperparameter"  # algmin: rows the hyperparameters, x the weights
    fig, axes = plt.subplots(
        3,
        3,
        figsize=(10, 8.5),
        sharex=transposed,
        sharey="row" if transposed else True,
        constrained_layout=True,
    )
    mesh = None
    for r, c in itertools.product(range(3), range(3)):
        hp = LANDSCAPE_HYPERPARAMETERS[r if transposed else c]
        weight = LANDSCAPE_WEIGHTS[c if transposed else r]
        ax = axes[r][c]
        name = cells.get((hp, weight))
        hp_axis = ax.yaxis if transposed else ax.xaxis
        if name is None or name in copies:
            why = (
                "no data" if name is None else f"not released:\n{name} is a copy of\n{copies[name]}"
            )
            ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes, fontsize=8)
            ax.set_facecolor("#eeeeee")
            hp_axis.set_ticks([])
        else:
            defaults = _grid_points(baseline, hp, weight)
            mesh = landscape_panel(
                landscapes[name],
                optimal=optimal,
                norm=norm,
                defaults=defaults[0] if defaults else None,
                incumbents=_grid_points(incumbents, hp, weight),
                ax=ax,
            )
            if hp != "gae_lambda":
                (ax.set_yscale if transposed else ax.set_xscale)("log")
            if hp == "gamma":  # the grid holds 1 - gamma: gamma grows to the right (or up)
                (ax.invert_yaxis if transposed else ax.invert_xaxis)()
                hp_axis.set_major_formatter(FuncFormatter(lambda v, _: f"{1 - v:.4g}"))
        if r == 2:
            ax.set_xlabel(WEIGHT_LABELS[weight] if transposed else HP_LABELS[hp])
        if c == 0:
            ax.set_ylabel(HP_LABELS[hp] if transposed else WEIGHT_LABELS[weight])
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, label="mean landing time (log scale)", shrink=0.6)
    fig.legend(handles=unique_handles(axes), loc="outside upper right", ncol=3)
    return fig


def _grid_points(
    configurations: pd.DataFrame | None, hp: str, weight: str
) -> list[tuple[float, float]]:
    """(hyperparameter value in the grid's units, weight) of each configuration."""
    column = HP_DISPLAY[hp]
    if configurations is None or column not in configurations or weight not in configurations:
        return []
    x = configurations[column].astype(float)
    if hp == "gamma":
        x = 1.0 - x  # display units hold the discount; the grid 1 - gamma
    return list(zip(x.tolist(), configurations[weight].astype(float).tolist(), strict=True))


def landscape_configurations(
    evaluations: pd.DataFrame,
    hpo: str,
    rpo: str,
    environment: str,
    algorithm: str,
    objective: str | None = None,
) -> pd.DataFrame:
    """One row per run of a cell of the landscape's (environment, algorithm), in display names.

    dehb/dehb: the joint optimisations' incumbents (the figures' dots: the paper draws the
    single-objective ones, `objective="single"`); base/base: the baseline (the dashed
    lines), whatever values it was given. Environments compare by their display name, so
    the published data's label matches ours.
    """
    same_env = evaluations["environment"].map(display) == display(environment)
    rows = evaluations[
        same_env
        & (evaluations["algorithm"] == algorithm)
        & (evaluations["hpo"] == hpo)
        & (evaluations["rpo"] == rpo)
        & ((evaluations["objective"] == objective) if objective else True)
    ]
    if rows.empty or "config_json" not in rows:
        return pd.DataFrame()
    runs = rows.drop_duplicates(["objective", "optimisation_seed"])
    return pd.DataFrame(
        [display_configuration(json.loads(t)) for t in runs["config_json"].dropna() if t]
    )
