"""Pictures of interval results: a codac paving (inner, boundary, outside)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["draw_paving", "save_paving_png"]


def draw_paving(ax: Any, paving: Any) -> None:
    """Draw ``paving`` on a matplotlib axis: O blue, inner magenta, boundary yellow, robots."""
    from matplotlib.collections import PolyCollection

    def polys(b: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                np.column_stack([b[:, 0], b[:, 1]]),
                np.column_stack([b[:, 2], b[:, 1]]),
                np.column_stack([b[:, 2], b[:, 3]]),
                np.column_stack([b[:, 0], b[:, 3]]),
            ],
            axis=1,
        )

    if paving.within is not None:
        for poly in getattr(paving.within, "geoms", [paving.within]):
            ext = np.asarray(poly.exterior.coords)
            ax.fill(ext[:, 0], ext[:, 1], color="#8fb8e8", lw=0)
            for r in poly.interiors:
                hole = np.asarray(r.coords)
                ax.fill(hole[:, 0], hole[:, 1], color="white", lw=0)
    if len(paving.inner):
        ax.add_collection(
            PolyCollection(polys(paving.inner), facecolor="#e040e0", edgecolor="#a000a0", lw=0.1)
        )
    if len(paving.boundary):
        ax.add_collection(
            PolyCollection(polys(paving.boundary), facecolor="#ffe14d", edgecolor="#b09000", lw=0.1)
        )
    if paving.robots is not None and len(paving.robots):
        r = paving.robots
        ax.plot(r[:, 0], r[:, 1], "k.", ms=3)
    x0, y0, x1, y1 = paving.box
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")




def save_paving_png(path, paving: Any, *, title: str | None = None, dpi: int = 150) -> None:
    """Draw a paving (figure 5a's colours: O blue, inner magenta, boundary yellow) to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..io import atomic_path

    fig = Figure(figsize=(7, 7))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_paving(ax, paving)
    ax.set_title(
        title
        or f"{paving.what}: eps={paving.eps:g}, inner {paving.inner_area:.4g} m², "
        f"outer {paving.outer_area:.4g} m²",
        fontsize=9,
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
