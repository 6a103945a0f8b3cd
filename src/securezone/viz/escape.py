"""The escape map: where witnesses exist, the band, and the longest witness paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..io import atomic_path
from .maps import SECURE, X_BLUE, add_scale_bar, classify, draw_classes
from .mission import draw_graticule

__all__ = ["draw_escape_map"]


def draw_escape_map(path: Path, emap, *, paths: int = 12, world=None) -> None:
    """Draw an :class:`~securezone.proof.escape.EscapeMap` into ``path`` (PNG).

    With the run's ``world`` a geographic run gets a lon/lat graticule (else axes in m).
    """
    prob, pm, cl, summary, k = emap.problem, emap.possible, emap.classified, emap.summary, emap.k
    counts = summary["counts"]
    times = prob.times
    g = prob.grid
    classes = classify(prob.raster, prob.raster.outer & ~pm)
    fig_w = 8.0
    fig = Figure(figsize=(fig_w, max(3.5, fig_w * g.ny / max(g.nx, 1))))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    layer = draw_classes(ax, prob.raster, classes)
    # the longest witness paths (most of the others wait where they are)
    wl = [w for w in cl.witnesses if w is not None]
    lengths = [float(np.hypot(*np.diff(w.points, axis=0).T).sum()) if len(w.points) > 1 else 0.0
               for w in wl]
    for q in np.argsort(lengths)[::-1][:paths]:
        w = wl[q]
        ax.plot(w.points[:, 0], w.points[:, 1], color="k", lw=1.6, alpha=0.6)
        ax.plot(w.points[:, 0], w.points[:, 1], color="w", lw=0.8)
    st = cl.status
    pts = cl.targets
    ax.plot(pts[st == "witness", 0], pts[st == "witness", 1], "o", ms=2.2, mfc="#37d67a",
            mec="k", mew=0.2, ls="none")
    ax.plot(pts[st == "band", 0], pts[st == "band", 1], "x", ms=3.5, color="#ff8c00", ls="none")
    bad = cl.witness_in_secure
    if bad.any():
        ax.plot(pts[bad, 0], pts[bad, 1], "*", ms=9, color="red", ls="none")
    last = prob.positions[k]
    if len(last):
        ax.plot(last[:, 0], last[:, 1], "o", ms=3, mfc="#ffd400", mec="k", mew=0.3, ls="none")
    ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
    ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
    ax.set_aspect("equal")
    add_scale_bar(ax)
    draw_graticule(ax, world, fontsize=9)
    handles = [
        Patch(color=X_BLUE, label="X: possible (raster)"),
        Patch(color=SECURE, label="secure (guaranteed)"),
        Line2D([], [], marker="o", ls="none", mfc="#37d67a", mec="k", label=f"witness ({counts['witness']})"),
        Line2D([], [], marker="x", ls="none", color="#ff8c00",
               label=f"no witness: uncertainty band ({counts['band']})"),
        Line2D([], [], color="w", label="longest witness paths"),
    ]
    if bad.any():
        handles.append(Line2D([], [], marker="*", ls="none", color="red",
                              label=f"witness INTO the secure zone ({int(bad.sum())})"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_title(f"escape at t = {times[k]:g} s: witnesses for "
                 f"{100 * summary['witness_fraction_outside_band']:.1f}% of X outside the 2-cell band "
                 f"({100 * summary['witness_fraction_all']:.1f}% of all)", fontsize=9)
    fig.tight_layout()
    layer.fit(110)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
