"""Pictures of a mission: the map, the animation and the secured area (paper figure 6).

Colours follow :mod:`securezone.viz.maps` and the paper: land tan, X (where an intruder
may be) blue, the guaranteed secure zone magenta, the uncertainty band pale magenta, the
anticausal part of the smoother green, robots yellow. The open sea beyond the mouth
(outside O) is grey-blue. Geographic worlds get a lon/lat graticule; every map has a
scale bar.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from ..io import atomic_path  # noqa: E402
from ..world.grid import WorldRaster  # noqa: E402
from ..world.sea import World  # noqa: E402
from .maps import (  # noqa: E402
    ANTICAUSAL,
    BAND,
    LAND,
    ROBOT,
    SECURE,
    X_BLUE,
    ClassLayer,
    add_scale_bar,
)

__all__ = [
    "OCEAN",
    "Panel",
    "class_raster",
    "draw_graticule",
    "save_mission_map",
    "save_area_plot",
    "save_mission_animation",
    "save_frame_strip",
]

Array = np.ndarray

#: the sea outside O, beyond the mouth
OCEAN = "#b9c9d6"
#: class codes: 0 land, 1 X, 2 band, 3 secure (causal), 4 anticausal only, 5 sea outside O
_CMAP = ListedColormap([LAND, X_BLUE, BAND, SECURE, ANTICAUSAL, OCEAN])


@dataclass
class Panel:
    """One time of a mission, for :func:`save_mission_map`."""

    t: float
    secure: Array
    outer: Array | None
    anticausal: Array | None
    positions: Array
    curve: Array | None
    fraction: float


def _ocean_mask(world: World, wr: WorldRaster) -> Array:
    """Cells outside O beyond the mouth, in the strip the mouth faces (open sea)."""
    g = wr.grid
    out = np.zeros(g.shape, bool)
    if world.mouth is None:
        return out
    c = shapely.get_coordinates(world.mouth)
    a, b = c[0], c[-1]
    L = float(np.linalg.norm(b - a))
    u = (b - a) / L
    nrm = np.array([u[1], -u[0]])
    cen = np.asarray(world.geometry.representative_point().coords[0])
    if nrm @ (cen - a) < 0:
        nrm = -nrm
    xc, yc = g.centers()
    # broadcast rows against columns (the same products as a meshgrid, without its two
    # full-grid copies: 0.5 GB at 100 m cells)
    X, Y = (xc - a[0])[None, :], (yc - a[1])[:, None]
    along = X * u[0] + Y * u[1]
    across = X * nrm[0] + Y * nrm[1]
    return (~wr.outer) & (across < 0) & (along > 0) & (along < L)


def class_raster(wr: WorldRaster, secure: Array, outer: Array | None = None,
                 anticausal: Array | None = None, ocean: Array | None = None) -> Array:
    """Per cell: 0 land, 1 X, 2 band, 3 secure (causal), 4 anticausal only, 5 sea outside O
    (:func:`securezone.viz.maps.classify`)."""
    from .maps import classify

    return classify(wr, secure, outer, anticausal, ocean)


def _crossing(u: Array, v: Array, level: float) -> float | None:
    """``v`` where the polyline ``(u, v)`` first crosses ``u = level`` (linear), or None."""
    k = np.flatnonzero(np.diff(np.sign(u - level)))
    if not len(k):
        return None
    i = k[0]
    w = (level - u[i]) / (u[i + 1] - u[i])
    return float(v[i] + w * (v[i + 1] - v[i]))


def _nice_step(span_deg: float) -> float:
    for st in (0.25, 0.5, 1.0, 2.0, 5.0, 10.0):
        if span_deg / st <= 8:
            return st
    return 20.0


def _fmt(v: float, pos: str, neg: str) -> str:
    h = pos if v > 0 else neg if v < 0 else ""
    s = f"{abs(v):.2f}".rstrip("0").rstrip(".")
    return f"{s}°{h}"


def draw_graticule(ax, world: World | None, step: float | None = None, fontsize: float = 7) -> None:
    """Meridians and parallels of a geographic world, labelled where they leave the axes.

    Does nothing but label the axes in metres for a metric world (or no world).
    """
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    if world is None or not world.frame.geographic:
        ax.set_xlabel("x (m)", fontsize=fontsize)
        ax.set_ylabel("y (m)", fontsize=fontsize)
        return
    fr = world.frame
    bx, by = np.meshgrid(np.linspace(x0, x1, 9), np.linspace(y0, y1, 9))
    lon, lat = fr.to_input(bx.ravel(), by.ravel())
    lon0, lon1 = float(np.min(lon)), float(np.max(lon))
    lat0, lat1 = float(np.min(lat)), float(np.max(lat))
    st = step or _nice_step(max(lon1 - lon0, lat1 - lat0))
    xt, xl, yt, yl = [], [], [], []
    for lo in np.arange(np.ceil(lon0 / st) * st, lon1 + 1e-9, st):
        la = np.linspace(lat0 - 1, lat1 + 1, 200)
        mx, my = fr.to_metric(np.full_like(la, lo), la)
        ax.plot(mx, my, color="k", lw=0.3, alpha=0.35, zorder=2)
        xx = _crossing(np.asarray(my), np.asarray(mx), y0)  # where it meets the bottom edge
        if xx is not None and x0 <= xx <= x1:
            xt.append(xx)
            xl.append(_fmt(lo, "E", "W"))
    for la in np.arange(np.ceil(lat0 / st) * st, lat1 + 1e-9, st):
        lo = np.linspace(lon0 - 1, lon1 + 1, 200)
        mx, my = fr.to_metric(lo, np.full_like(lo, la))
        ax.plot(mx, my, color="k", lw=0.3, alpha=0.35, zorder=2)
        yy = _crossing(np.asarray(mx), np.asarray(my), x0)  # where it meets the left edge
        if yy is not None and y0 <= yy <= y1:
            yt.append(yy)
            yl.append(_fmt(la, "N", "S"))
    ax.set_xticks(xt, xl, fontsize=7)
    ax.set_yticks(yt, yl, fontsize=7)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def _mouth(ax, world: World, open_boundary: bool) -> None:
    if world.mouth is None:
        return
    c = shapely.get_coordinates(world.mouth)
    if open_boundary:
        ax.plot(c[:, 0], c[:, 1], color="#e8590c", lw=1.6, ls="-", zorder=4)
    else:
        ax.plot(c[:, 0], c[:, 1], color="k", lw=0.8, ls="--", zorder=4)


def _legend(ax, open_boundary: bool, has_anti: bool, has_band: bool, mouth: bool, loc="upper left",
            fontsize: float = 6.5, below: bool = False):
    h = [Patch(color=X_BLUE, label="X: an intruder may be here"),
         Patch(color=SECURE, label="secure (guaranteed, causal)")]
    if has_anti:
        h.append(Patch(color=ANTICAUSAL, label="secure (anticausal, smoother)"))
    if has_band:
        h.append(Patch(color=BAND, label="uncertainty band (outer approx.)"))
    h.append(plt.Line2D([], [], ls="", marker="o", mfc=ROBOT, mec="k", mew=0.4, ms=5, label="robots"))
    if mouth:
        if open_boundary:
            h.append(plt.Line2D([], [], color="#e8590c", lw=1.6, label="open mouth: intruders enter"))
        else:
            h.append(plt.Line2D([], [], color="k", lw=0.8, ls="--", label="mouth (closed)"))
    h.append(Patch(color=LAND, label="land"))
    h.append(Patch(color=OCEAN, label="sea outside O"))
    if below:  # under the map, where it hides nothing
        ax.legend(handles=h, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2,
                  fontsize=fontsize, frameon=False)
    else:
        ax.legend(handles=h, loc=loc, fontsize=fontsize, framealpha=0.9)


def _days(t: float) -> str:
    return f"{t / 86400:.2f} d" if t >= 86400 else f"{t / 3600:.1f} h"


def save_mission_map(path: str | Path, world: World, wr: WorldRaster, panels: Sequence[Panel], *,
                     title: str = "", dpi: int = 110, open_boundary: bool = False) -> None:
    """Side-by-side maps of the mission at the given times (the paper's figure 6).

    Each panel shows land, X (blue), the guaranteed secure zone (magenta), the anticausal
    part of the smoother (green), the uncertainty band (pale), the barrier ellipse, the
    robots (yellow), the mouth, a scale bar and the lon/lat graticule.
    """
    g = wr.grid
    ocean = _ocean_mask(world, wr)
    aspect = g.ny / g.nx
    w_in = 5.2
    fig, axes = plt.subplots(1, len(panels), figsize=(w_in * len(panels), w_in * aspect + 0.9),
                             squeeze=False)
    layers = []
    for ax, p in zip(axes[0], panels, strict=True):
        cls = class_raster(wr, p.secure, p.outer, p.anticausal, ocean)
        layers.append(ClassLayer(ax, cls, g.extent, cmap=_CMAP, vmax=5))
        _mouth(ax, world, open_boundary)
        if p.curve is not None:
            ax.plot(p.curve[:, 0], p.curve[:, 1], color="k", lw=0.5, alpha=0.7, zorder=5)
        ax.plot(p.positions[:, 0], p.positions[:, 1], "o", ms=2.6, mfc=ROBOT, mec="k", mew=0.3, zorder=6)
        ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
        ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
        ax.set_aspect("equal")
        draw_graticule(ax, world)
        add_scale_bar(ax)
        anti = (wr.area_of(p.anticausal) / wr.area) if p.anticausal is not None else None
        sub = f"t = {_days(p.t)}: {100 * p.fraction:.1f}% proven secure"
        if anti:
            sub += f", +{100 * anti:.1f}% anticausal"
        ax.set_title(sub, fontsize=8.5)
    _legend(axes[0][0], open_boundary, any(p.anticausal is not None for p in panels),
            any(p.outer is not None for p in panels), world.mouth is not None)
    if title:
        fig.suptitle(title, fontsize=9.5)
    fig.tight_layout()
    for layer in layers:
        layer.fit(dpi)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def save_area_plot(path: str | Path, times: Array, causal_km2, outer_km2, smoothed_km2, world_km2: float,
                   *, title: str = "") -> None:
    """Secured area against time: causal (inner and outer approximations) and smoothed."""
    t = np.asarray(times) / 86400.0
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    pc = 100.0 / world_km2
    ax.fill_between(t, np.asarray(causal_km2) * pc, np.asarray(outer_km2) * pc, color=BAND, alpha=0.6,
                    lw=0, label="uncertainty band (outer approximation)")
    ax.plot(t, np.asarray(causal_km2) * pc, color=SECURE, lw=1.6, label="causal secure zone (guaranteed)")
    if smoothed_km2 is not None:
        ax.plot(t, np.asarray(smoothed_km2) * pc, color=ANTICAUSAL, lw=1.4,
                label="complete secure zone (smoother: causal ∪ anticausal)")
    ax.axhline(80, color="k", lw=0.6, ls=":")
    ax.set_xlabel("time (days)")
    ax.set_ylabel("% of O proven free of intruders")
    ax.set_ylim(0, 101)
    ax.set_xlim(t[0], t[-1])
    ax.grid(True, lw=0.3)
    sec = ax.secondary_yaxis("right", functions=(lambda p: p / pc / 1e3, lambda a: a * 1e3 * pc))
    sec.set_ylabel("thousand km²")
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=8.5)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _render_frames(world: World, wr: WorldRaster, times: Array, positions: Array,
                   masks: Callable[[int], tuple[Array, Array | None]], idx: Array, *,
                   curve: Callable[[float], Array | None] | None, open_boundary: bool, title: str,
                   size: float = 5.0, dpi: int = 88, blit: bool = True,
                   fractions: Callable[[int], tuple[float, float]] | None = None) -> list[Array]:
    """Frames of the mission as RGB arrays.

    ``fractions(k)``: the causal and anticausal-only secured fractions of sample ``k``
    for the titles, when the caller has them (a mission's summary); otherwise they are
    summed from the masks (two passes over the grid a frame).

    With ``blit``, what no frame changes (tick labels, the legend under the map: most of
    a frame's text) is drawn once and each frame redraws only the axes' own artists over
    it, in their z-order: the same picture (``tests/viz/test_class_layer.py``).
    """
    g = wr.grid
    ocean = _ocean_mask(world, wr)
    aspect = g.ny / g.nx
    fig, ax = plt.subplots(figsize=(size, size * aspect + 0.45 + 0.22 * size), dpi=dpi)
    try:
        causal, anti = masks(int(idx[0]))
        layer = ClassLayer(ax, class_raster(wr, causal, None, anti, ocean), g.extent, cmap=_CMAP,
                           vmax=5)
        _mouth(ax, world, open_boundary)
        (line,) = ax.plot([], [], color="k", lw=0.5, alpha=0.7, zorder=5)
        # robots large enough to see at the frame size (a few hundred pixels for a sea)
        (dots,) = ax.plot([], [], "o", ms=max(2.5, 0.6 * size), mfc=ROBOT, mec="k", mew=0.3, zorder=6)
        ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
        ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
        ax.set_aspect("equal")
        draw_graticule(ax, world)
        add_scale_bar(ax)
        # every frame says what its colours are (a frame is often seen alone)
        _legend(ax, open_boundary, anti is not None, False, world.mouth is not None,
                fontsize=max(4.5, 1.1 * size), below=True)
        ttl = ax.set_title("", fontsize=7.5)
        fig.tight_layout()
        layer.fit(dpi)  # frames of a fine grid: a block of cells a pixel, not every cell
        moving = []
        if blit:
            fixed = {ax.xaxis, ax.yaxis, ax.patch, ax.get_legend()}
            moving = sorted((a for a in ax.get_children() if a not in fixed), key=lambda a: a.get_zorder())
            for a in moving:
                a.set_animated(True)
            fig.canvas.draw()
            background = fig.canvas.copy_from_bbox(fig.bbox)
        frames = []
        for k in idx:
            k = int(k)
            causal, anti = masks(k)
            layer.update_masks(wr, causal, None, anti, ocean)
            c = curve(float(times[k])) if curve is not None else None
            if c is not None:
                line.set_data(c[:, 0], c[:, 1])
            dots.set_data(positions[k, :, 0], positions[k, :, 1])
            if fractions is not None:
                fc, fa = fractions(k)
            else:
                fc = wr.area_of(causal) / wr.area
                fa = (wr.area_of(anti) / wr.area) if anti is not None else 0.0
            txt = f"{title}   t = {_days(float(times[k]))}   secure {100 * fc:.1f}%"
            if anti is not None:
                txt += f" (+{100 * fa:.1f}% anticausal)"
            ttl.set_text(txt)
            if blit:
                fig.canvas.restore_region(background)
                for a in moving:
                    ax.draw_artist(a)
            else:
                fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
        return frames
    finally:
        plt.close(fig)


def save_mission_animation(path: str | Path, world: World, wr: WorldRaster, times: Array,
                           positions: Array, masks: Callable[[int], tuple[Array, Array | None]], *,
                           curve: Callable[[float], Array | None] | None = None, frames: int = 120,
                           fps: int = 12, open_boundary: bool = False, title: str = "",
                           fractions: Callable[[int], tuple[float, float]] | None = None) -> Path:
    """The whole mission as an MP4 (with ffmpeg) or an animated GIF; returns the file written.

    ``masks(k)`` gives the causal secure cells and the anticausal-only cells at sample ``k``
    (``fractions(k)``, optional: their secured fractions, for the titles). At most
    ``frames`` evenly spaced samples are drawn (the last one always).
    """
    from .fleet import write_movie

    path = Path(path)
    K = len(times)
    idx = np.unique(np.round(np.linspace(0, K - 1, min(frames, K))).astype(int))
    images = _render_frames(world, wr, times, positions, masks, idx, curve=curve,
                            open_boundary=open_boundary, title=title, fractions=fractions)
    images += [images[-1]] * max(1, fps)  # rest on the last frame for a second
    return write_movie(path, images, fps)


def save_frame_strip(path: str | Path, world: World, wr: WorldRaster, times: Array, positions: Array,
                     masks: Callable[[int], tuple[Array, Array | None]], ks: Sequence[int], *,
                     curve: Callable[[float], Array | None] | None = None, open_boundary: bool = False,
                     title: str = "", size: float = 3.8, dpi: int = 90,
                     fractions: Callable[[int], tuple[float, float]] | None = None) -> None:
    """A row of animation frames at samples ``ks`` (a small picture for the docs)."""
    from PIL import Image

    imgs = _render_frames(world, wr, times, positions, masks, np.asarray(ks), curve=curve,
                          open_boundary=open_boundary, title=title, size=size, dpi=dpi,
                          fractions=fractions)
    h = max(i.shape[0] for i in imgs)
    strip = np.concatenate([np.pad(i, ((0, h - i.shape[0]), (0, 4), (0, 0)), constant_values=255)
                            for i in imgs], axis=1)
    img = Image.fromarray(strip).quantize(colors=64, method=Image.Quantize.MEDIANCUT,
                                          dither=Image.Dither.NONE)
    with atomic_path(path) as tmp:
        img.save(tmp, format="PNG", optimize=True)
