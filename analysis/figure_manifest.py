"""What a figure draws, as data: the manifest written beside each figure (`<name>.json`).

Per panel its title, axis labels, limits and scales, and every series (line, scatter,
patch collection) with its label, colour and number of points; the figure's legend with each
entry's colour. Tests read it to catch a legend that names the wrong colour or a panel that
lost a series, without comparing pixels.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import Collection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D


def _colour(artist: Any) -> str | None:
    """The artist's colour as #rrggbb (a collection's first face or edge colour)."""
    if isinstance(artist, Line2D):
        return to_hex(cast(Any, artist.get_color()))
    if isinstance(artist, Collection):
        for colours in (artist.get_facecolor(), artist.get_edgecolor()):
            if len(colours):
                return to_hex(cast(Any, colours[0]))
    getter = getattr(artist, "get_facecolor", None)
    return to_hex(getter()) if getter is not None else None


def _series(ax: Axes) -> list[dict[str, Any]]:
    drawn: list[dict[str, Any]] = []
    for line in ax.get_lines():
        drawn.append(
            {
                "kind": "line",
                "label": str(line.get_label()),
                "colour": _colour(line),
                "points": int(np.size(line.get_xdata())),
            }
        )
    for collection in ax.collections:
        offsets = collection.get_offsets()
        drawn.append(
            {
                "kind": type(collection).__name__,
                "label": str(collection.get_label()),
                "colour": _colour(collection),
                "points": int(np.shape(offsets)[0]) if np.ndim(offsets) == 2 else 0,
            }
        )
    return drawn


def _panel(ax: Axes) -> dict[str, Any]:
    return {
        "title": ax.get_title(),
        "xlabel": ax.get_xlabel(),
        "ylabel": ax.get_ylabel(),
        "xlim": [float(v) for v in ax.get_xlim()],
        "ylim": [float(v) for v in ax.get_ylim()],
        "xscale": ax.get_xscale(),
        "yscale": ax.get_yscale(),
        "xticklabels": [t.get_text() for t in ax.get_xticklabels() if t.get_text()],
        "series": _series(ax),
    }


def figure_manifest(fig: Figure) -> dict[str, Any]:
    """The figure's panels (colour bars left out) and its legends' entries with their colours."""
    panels = [_panel(ax) for ax in fig.axes if ax.get_label() != "<colorbar>"]
    legends = [*fig.legends, *(ax.legend_ for ax in fig.axes if ax.legend_ is not None)]
    entries = [
        {"label": text.get_text(), "colour": _colour(handle)}
        for legend in legends
        for text, handle in zip(legend.get_texts(), legend.legend_handles, strict=True)
    ]
    title = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    return {"title": title, "panels": panels, "legend": entries}
