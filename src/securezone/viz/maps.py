"""Maps of the world, the possible set X and the secure zone S (paper figures 5 and 6).

Colours follow the paper: the sea O light, X (where an intruder may be) blue, the
guaranteed secure zone magenta, the band between the inner and outer approximations
pale magenta, the anticausal part of the smoother green, robots yellow.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numba as nb  # noqa: E402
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
    5 sea outside O (``ocean``, drawn by the mission maps): on ``world.outer``, secure
    wins, then anticausal only, then the band (``outer & ~inner``), else X; elsewhere the
    ocean, else land. One rule, the kernel of :func:`classify_blocks` (blocks of one cell)."""
    return classify_blocks(world, inner, outer, anticausal, ocean, factor=1)


#: the order in which a block of cells drawn as one pixel shows its classes: the least
#: secure first (X, band, anticausal only, land, open ocean, then causal secure), so a
#: picture never shows more secure sea than the raster holds
_DRAW_RANK = np.array([3, 6, 5, 1, 4, 2], np.uint8)  # rank of class code 0..5
_RANK_CODE = np.zeros(7, np.uint8)
_RANK_CODE[_DRAW_RANK] = np.arange(6, dtype=np.uint8)


def least_secure_blocks(classes: np.ndarray, factor: int) -> np.ndarray:
    """Reduce a class raster by ``factor`` in each direction, each block showing the least
    secure class of its cells (:data:`_DRAW_RANK`); the last blocks of a row or column
    take the cells that are left (the raster is padded with nothing).

    A picture drawn smaller than its cells resamples them, and nearest-neighbour
    resampling keeps one cell of each pixel: a secure pixel could hide X. Drawn from
    these blocks, each at least a pixel, the picture errs on the safe side only.
    """
    if factor <= 1:
        return classes
    rank = _DRAW_RANK[classes]
    ny, nx = rank.shape
    pad = ((0, -ny % factor), (0, -nx % factor))
    if pad[0][1] or pad[1][1]:
        rank = np.pad(rank, pad)  # rank 0: a padded cell never wins its block
    by, bx = rank.shape[0] // factor, rank.shape[1] // factor
    # rows first (whole rows at a time), then columns of the f-times smaller array
    rows = rank.reshape(by, factor, rank.shape[1]).max(axis=1)
    return _RANK_CODE[rows.reshape(by, bx, factor).max(axis=2)]


@nb.njit(cache=True, parallel=True)
def _class_blocks(outer, inner, band, anti, ocean, has, factor, rank, out):
    """Rank of the least secure class of each block (``out``, zeros on entry), the
    classes of :func:`classify` computed cell by cell; rows of blocks in parallel."""
    ny, nx = outer.shape
    for bi in nb.prange(out.shape[0]):
        for i in range(bi * factor, min((bi + 1) * factor, ny)):
            for bj in range(out.shape[1]):
                r = out[bi, bj]
                for j in range(bj * factor, min((bj + 1) * factor, nx)):
                    if outer[i, j]:
                        if inner[i, j]:
                            c = 3
                        elif has[1] and anti[i, j]:
                            c = 4
                        elif has[0] and band[i, j]:
                            c = 2
                        else:
                            c = 1
                    elif has[2] and ocean[i, j]:
                        c = 5
                    else:
                        c = 0
                    if rank[c] > r:
                        r = rank[c]
                out[bi, bj] = r


def classify_blocks(
    world: WorldRaster,
    inner: np.ndarray,
    outer: np.ndarray | None = None,
    anticausal: np.ndarray | None = None,
    ocean: np.ndarray | None = None,
    factor: int = 1,
) -> np.ndarray:
    """``least_secure_blocks(classify(world, inner, outer, anticausal, ocean), factor)`` in
    one pass over the cells, without the class raster (an animation's frames on a fine
    grid: 30 M cells a frame at 100 m)."""
    o = np.ascontiguousarray(world.outer, bool)
    ny, nx = o.shape
    f = max(int(factor), 1)
    none = np.zeros((1, 1), bool)

    def arr(a):
        if a is None:
            return none
        if np.shape(a) != (ny, nx):  # (the kernel reads without bounds checks)
            raise ValueError(f"a mask of shape {np.shape(a)} on a world of {ny} x {nx} cells")
        return np.ascontiguousarray(a, bool)

    rank = np.zeros((-(-ny // f), -(-nx // f)), np.uint8)
    has = np.array([outer is not None, anticausal is not None, ocean is not None])
    _class_blocks(o, arr(inner), arr(outer), arr(anticausal), arr(ocean), has, f, _DRAW_RANK,
                  rank)
    return _RANK_CODE[rank]


class ClassLayer:
    """A class raster (:func:`classify`) drawn on ``ax`` with at least a pixel a block.

    Call :meth:`fit` once the figure's layout is final, with the resolution it will be
    drawn at: the raster is then drawn by :func:`least_secure_blocks` of the smallest
    factor that makes a block at least a pixel (the cells themselves when they already
    are). :meth:`update` draws new classes with the same factor (animation frames).
    """

    def __init__(self, ax, classes: np.ndarray, extent, *, cmap, vmax: int, zorder: float = 1):
        self.ax, self.extent, self.factor = ax, tuple(float(v) for v in extent), 1
        self.image = ax.imshow(classes, origin="lower", extent=self.extent, cmap=cmap, vmin=0,
                               vmax=vmax, interpolation="nearest", zorder=zorder)
        self.shape = classes.shape
        self._classes = classes
        self._masks = None  # (what :meth:`update_masks` drew last)

    def fit(self, dpi: float) -> int:
        """Choose the block factor for drawing at ``dpi``; returns it."""
        ax = self.ax
        ax.apply_aspect()
        box = ax.get_window_extent()
        scale = dpi / ax.figure.dpi
        (xa, xb), (ya, yb) = ax.get_xlim(), ax.get_ylim()
        x0, x1, y0, y1 = self.extent
        ny, nx = self.shape
        # one cell in pixels, along x and along y
        cell_px = min(box.width * scale * (x1 - x0) / nx / abs(xb - xa),
                      box.height * scale * (y1 - y0) / ny / abs(yb - ya))
        self.factor = max(1, int(np.ceil(1.0 / cell_px - 1e-9))) if cell_px > 0 else 1
        if self._classes is not None:
            self.update(self._classes)
        else:
            self.update_masks(*self._masks)
        return self.factor

    def update(self, classes: np.ndarray) -> None:
        """Draw ``classes`` (same shape) with the factor of the last :meth:`fit`."""
        self._classes = classes
        self._show(least_secure_blocks(classes, self.factor))

    def update_masks(self, world: WorldRaster, inner: np.ndarray, outer=None, anticausal=None,
                     ocean=None) -> None:
        """:meth:`update` with ``classify(world, inner, outer, anticausal, ocean)``, reduced
        to blocks in one pass (:func:`classify_blocks`)."""
        self._classes, self._masks = None, (world, inner, outer, anticausal, ocean)
        self._show(classify_blocks(world, inner, outer, anticausal, ocean, self.factor))

    def _show(self, shown: np.ndarray) -> None:
        f = self.factor
        x0, x1, y0, y1 = self.extent
        ny, nx = self.shape
        # padded blocks reach past the grid; the axes' limits clip them
        self.image.set_data(shown)
        self.image.set_extent((x0, x0 + shown.shape[1] * f * (x1 - x0) / nx,
                               y0, y0 + shown.shape[0] * f * (y1 - y0) / ny))


def draw_classes(ax, world: WorldRaster, classes: np.ndarray, *, extent=None) -> ClassLayer:
    """Draw the class raster of :func:`classify` over the world's extent; call
    :meth:`ClassLayer.fit` on the result before saving."""
    cmap = ListedColormap([LAND, X_BLUE, BAND, SECURE, ANTICAUSAL])
    return ClassLayer(ax, classes, extent or world.grid.extent, cmap=cmap, vmax=4)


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
    classes = classify(world, inner, outer, anticausal)
    w, h = g.nx, g.ny
    fig_w = 7.5
    fig, ax = plt.subplots(figsize=(fig_w, max(3.0, fig_w * h / max(w, 1))))
    layer = draw_classes(ax, world, classes)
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
    layer.fit(dpi)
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
