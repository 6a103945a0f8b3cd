"""The static case's picture (figure 5a): the raster's sets beside codac's paving."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from shapely.geometry.base import BaseGeometry

__all__ = ["draw_static"]


def draw_static(
    path: Path,
    raster,
    paving,
    world_geom: BaseGeometry,
    positions: np.ndarray,
    d: float,
    t: float,
    check,
) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    from ..io import atomic_path
    from .interval import draw_paving

    grid = raster.world.grid
    fig = Figure(figsize=(13, 6.5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, sharex=True, sharey=True)
    # raster: 0 outside O, 1 X (blue), 2 band (yellow), 3 inner secure in O (magenta)
    img = np.zeros(grid.shape, dtype=np.int8)
    img[raster.world.outer] = 1
    img[raster.world.outer & raster.secure_outer] = 2
    img[raster.world.outer & raster.secure_inner] = 3
    cmap = ListedColormap(["white", "#8fb8e8", "#ffe14d", "#e040e0"])
    ax1.imshow(
        img, origin="lower", extent=grid.extent, cmap=cmap, vmin=0, vmax=3, interpolation="nearest"
    )
    ax1.set_title(
        f"raster, cell {grid.h:g} m: inner {check.raster_inner:.4g} m², "
        f"outer {check.raster_outer:.4g} m²",
        fontsize=9,
    )
    draw_paving(ax2, paving)
    ax2.set_title(
        f"codac, eps {paving.eps:g} m: inner {check.codac_inner:.4g} m², "
        f"outer {check.codac_outer:.4g} m²",
        fontsize=9,
    )
    for ax in (ax1, ax2):
        ax.plot(positions[:, 0], positions[:, 1], "k.", ms=3)
        for poly in getattr(world_geom, "geoms", [world_geom]):
            for ring in [poly.exterior, *poly.interiors]:
                xy = np.asarray(ring.coords)
                ax.plot(xy[:, 0], xy[:, 1], "k-", lw=0.5)
        ax.set_aspect("equal")
    x0, y0, x1, y1 = world_geom.bounds
    ax1.set_xlim(x0 - d * 0.05, x1 + d * 0.05)
    ax1.set_ylim(y0 - d * 0.05, y1 + d * 0.05)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    legend = [Patch(color="#8fb8e8", label="X: an intruder may be here (eq. 12)"),
              Patch(color="#ffe14d", label="undecided: band (raster) / boundary boxes (codac)"),
              Patch(color="#e040e0", label="secure (guaranteed inner)"),
              Line2D([], [], ls="", marker=".", color="k", label="robots")]
    fig.legend(handles=legend, loc="lower center", ncol=4, fontsize=8, frameon=False)
    for ax in (ax1, ax2):
        ax.set_xlabel("x (m)", fontsize=8)
    ax1.set_ylabel("y (m)", fontsize=8)
    verdict = "OK" if check.ok else "FAILED"
    fig.suptitle(
        f"Static secure zone at t={t:g} (eq. 12, figure 5a), range {d:g} m, "
        f"{len(positions)} robots; cross-check {verdict}",
        fontsize=10,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")

