"""A landscape's grid in the basic sweeper's grammar (resolver `hpo_rs.landscape_axis`).

`landscape` (conf/landscape/) is this layer's top-level key: a training ignores it.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

KEYS = frozenset({"landscape"})  # top-level keys of this layer

GRID_SPACINGS = ("linear", "geometric")


def grid(low: float, high: float, points: int, spacing: str) -> list[float]:
    """An axis of a landscape grid: `points` values from low to high, linear or geometric."""
    if spacing not in GRID_SPACINGS:
        raise ValueError(f"grid spacing {spacing!r}; allowed: {', '.join(GRID_SPACINGS)}")
    if points < 1:
        raise ValueError(f"`landscape.points` is {points}; it must be at least 1")
    spaced = np.linspace if spacing == "linear" else np.geomspace
    values = spaced(low, high, points)
    return [float(v) for v in values]


def landscape_axis(name: str, *, _root_: DictConfig) -> str:
    """One axis of the landscape grid in the basic sweeper's grammar (`a,b,c`), or its seeds.

    The experiment file names the config key of each axis; `landscape.axes.<name>` its range
    and spacing, `landscape.points` the grid size (conf/landscape/default.yaml).
    """
    landscape = _root_.landscape
    if name == "seeds":
        return ",".join(str(int(s)) for s in landscape.seeds)
    if name not in landscape.axes:
        raise ValueError(
            f"no landscape axis {name!r}; allowed: {', '.join(map(str, landscape.axes))}"
        )
    for role in ("hyperparameter", "weight"):
        if str(landscape[role]) not in landscape.axes:
            raise ValueError(
                f"`landscape.{role}` is {landscape[role]!r}; allowed: "
                f"{', '.join(map(str, landscape.axes))}"
            )
    axis = landscape.axes[name]
    values = grid(float(axis.low), float(axis.high), int(landscape.points), str(axis.spacing))
    return ",".join(repr(v) for v in values)
