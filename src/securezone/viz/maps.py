"""Maps of the world, the possible set X and the secure zone S (paper figures 5 and 6).

Colours follow the paper: the sea O light, X (where an intruder may be) blue, the
guaranteed secure zone magenta, the band between the inner and outer approximations
pale magenta, the anticausal part of the smoother green, robots yellow.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from ..io import atomic_path  # noqa: E402
from ..world.grid import WorldRaster  # noqa: E402

LAND = "#d9cbb0"
SEA = "#cfe6f5"
X_BLUE = "#2b6cb0"
SECURE = "#d1188c"
BAND = "#f2a7d3"
ANTICAUSAL = "#2fa84f"
ROBOT = "#ffd400"

#: class codes of :func:`classify`
CODES = {"outside": 0, "possible": 1, "band": 2, "secure": 3, "anticausal": 4, "ocean": 5}


def classify(
    world: WorldRaster,
    inner: np.ndarray,
    outer: np.ndarray | None = None,
    anticausal: np.ndarray | None = None,
    ocean: np.ndarray | None = None,
) -> np.ndarray:
    """Per cell: 0 outside O, 1 possible (X), 2 band, 3 secure (causal), 4 anticausal only,
    5 sea outside O (``ocean``, drawn by the mission maps)."""
    c = np.zeros(world.outer.shape, np.uint8)
    if ocean is not None:
        c[ocean] = 5
    c[world.outer] = 1
    if outer is not None:
        c[world.outer & outer & ~inner] = 2
    if anticausal is not None:
        c[world.outer & anticausal & ~inner] = 4
    c[world.outer & inner] = 3
    return c


def draw_classes(ax, world: WorldRaster, classes: np.ndarray, *, extent=None) -> None:
    """Draw the class raster of :func:`classify` (possibly sampled) over the world's extent."""
    cmap = ListedColormap([LAND, X_BLUE, BAND, SECURE, ANTICAUSAL])
    ax.imshow(
        classes,
        origin="lower",
        extent=extent or world.grid.extent,
        cmap=cmap,
        vmin=0,
        vmax=4,
        interpolation="nearest",
    )


def add_scale_bar(ax, length_m: float | None = None) -> None:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    span = x1 - x0
    if length_m is None:
        raw = span / 5
        p = 10 ** np.floor(np.log10(raw))
        length_m = float(min((1, 2, 5, 10), key=lambda m: abs(m * p - raw)) * p)
    xs = x0 + 0.05 * span
    ys = y0 + 0.05 * (y1 - y0)
    ax.plot([xs, xs + length_m], [ys, ys], color="k", lw=3, solid_capstyle="butt")
    label = f"{length_m / 1000:g} km" if length_m >= 1000 else f"{length_m:g} m"
    ax.text(xs + length_m / 2, ys + 0.015 * (y1 - y0), label, ha="center", va="bottom", fontsize=8)


def save_secure_zone_png(
    path: str | Path,
    world: WorldRaster,
    inner: np.ndarray,
    outer: np.ndarray | None,
    *,
    tracks: list[np.ndarray] | None = None,
    last_positions: np.ndarray | None = None,
    title: str = "",
    anticausal: np.ndarray | None = None,
    graticule=None,
    dpi: int = 110,
) -> None:
    """Draw O, X and S (inner magenta, band pale) with robot tracks, and save a PNG.

    ``graticule`` is an optional callable ``graticule(ax)`` drawing lon/lat lines.
    """
    g = world.grid
    # a picture needs no more than ~2000 pixels a side: sample larger grids first
    stride = max(1, int(np.ceil(max(g.nx, g.ny) / 2000)))
    if stride > 1:
        sl = (slice(None, None, stride), slice(None, None, stride))
        world = WorldRaster(
            grid=g, inner=world.inner[sl], outer=world.outer[sl],
            boundary_fraction=world.boundary_fraction[sl],
        )
        inner = inner[sl]
        outer = outer[sl] if outer is not None else None
        anticausal = anticausal[sl] if anticausal is not None else None
    classes = classify(world, inner, outer, anticausal)
    w, h = g.nx, g.ny
    fig_w = 7.5
    fig, ax = plt.subplots(figsize=(fig_w, max(3.0, fig_w * h / max(w, 1))))
    draw_classes(ax, world, classes)
    if tracks:
        for tr in tracks:
            if len(tr) > 1:
                ax.plot(tr[:, 0], tr[:, 1], color=ROBOT, lw=0.6, alpha=0.6)
    if last_positions is not None and len(last_positions):
        ax.plot(
            last_positions[:, 0], last_positions[:, 1], "o", ms=3.5, mfc=ROBOT, mec="k", mew=0.4
        )
    ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
    ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
    ax.set_aspect("equal")
    if graticule is not None:
        graticule(ax)
    else:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    add_scale_bar(ax)
    from matplotlib.patches import Patch

    handles = [
        Patch(color=X_BLUE, label="X: intruder possible"),
        Patch(color=SECURE, label="secure (guaranteed)"),
    ]
    if outer is not None:
        handles.append(Patch(color=BAND, label="uncertainty band"))
    if anticausal is not None:
        handles.append(Patch(color=ANTICAUSAL, label="secure (anticausal)"))
    handles.append(Patch(color=LAND, label="outside O"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def time_axis(times) -> tuple[float, str]:
    """A readable unit for a time axis: ``(seconds per unit, label)`` (s, min, h or days)."""
    span = float(np.max(times) - np.min(times)) if len(times) else 0.0
    for scale, unit in ((86400.0, "days"), (3600.0, "h"), (60.0, "min")):
        if span >= 3 * scale:
            return scale, f"t ({unit})"
    return 1.0, "t (s)"
