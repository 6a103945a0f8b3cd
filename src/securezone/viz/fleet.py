"""Pictures of fleet runs, drawn like the paper's figures 1 to 3.

* :func:`save_snapshots`: eight panels in time order (figures 2 and 3): robots as
  oriented triangles, the formation curve and the setpoints (circle, ellipse) or the
  leader's planned path and its trail (convoy), recent trails (flocking).
* :func:`save_animation`: the whole run as an animated GIF (Pillow), or an MP4 when an
  ``ffmpeg`` executable is on the ``PATH``.

Matplotlib runs with the Agg backend; every file is written under a temporary name and
renamed (:func:`securezone.io.atomic_path`).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from PIL import Image  # noqa: E402

from ..fleet.simulate import Simulation  # noqa: E402
from ..io import atomic_path  # noqa: E402

__all__ = ["triangles", "FleetView", "default_title", "save_snapshots", "save_animation"]

Array = np.ndarray

ROBOT = "#1f4e9c"
LEADER = "#d62728"
SETPOINT = "#d62728"
CURVE = "#7fb3d5"
TRAIL = "#9a9a9a"


def triangles(xy: Array, heading: Array, size: float) -> Array:
    """``(n, 3, 2)`` vertices of isosceles triangles pointing along ``heading``.

    Parameters
    ----------
    xy
        ``(n, 2)`` centres.
    heading
        ``(n,)`` headings (rad).
    size
        Length of a triangle from tail to nose.
    """
    base = np.array([[0.6, 0.0], [-0.4, 0.3], [-0.4, -0.3]]) * size
    c, s = np.cos(heading), np.sin(heading)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    return np.einsum("nij,vj->nvi", rot, base) + xy[:, None, :]


class FleetView:
    """Draws one time of a :class:`~securezone.fleet.simulate.Simulation` on an axes.

    The artists are created once and updated by :meth:`update`, which keeps animations
    fast.

    Parameters
    ----------
    ax
        Matplotlib axes.
    sim
        The run.
    limits
        Fixed ``(x0, x1, y0, y1)``; ``None`` follows the flock (flocking) or fits the
        whole run (formations).
    trail
        Seconds of past trajectory drawn behind each robot (default 15 s for flocking,
        4 s for the formations, none for the convoy, which draws the leader's last minute).
    size_fraction
        Triangle length as a fraction of the view's span.
    """

    def __init__(
        self,
        ax,
        sim: Simulation,
        limits=None,
        trail: float | None = None,
        size_fraction: float = 0.035,
    ):
        self.ax, self.sim = ax, sim
        self.follow = limits is None and sim.scenario == "flocking"
        self.limits = limits if limits is not None else _fit_limits(sim)
        span = max(self.limits[1] - self.limits[0], self.limits[3] - self.limits[2])
        self.size = size_fraction * span
        if trail is None:
            trail = {"flocking": 15.0, "convoy": 0.0}.get(sim.scenario, 4.0)
        self.trail = trail
        n = sim.states.shape[1]
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.5)
        self.curve = ax.plot([], [], color=CURVE, lw=1.2, zorder=1)[0] if sim.curve else None
        self.path = None
        if sim.scenario == "convoy":
            self.path = ax.plot([], [], color=TRAIL, lw=1.0, zorder=1)[0]
        self.trails = LineCollection([], colors=TRAIL, linewidths=0.6, zorder=1)
        ax.add_collection(self.trails)
        colors = [ROBOT] * n
        if sim.scenario == "convoy":
            colors[0] = LEADER
        self.robots = PolyCollection(
            [], facecolors=colors, edgecolors="k", linewidths=0.4, zorder=3
        )
        ax.add_collection(self.robots)
        self.points = None
        if sim.setpoints is not None and sim.scenario != "convoy":
            self.points = ax.plot([], [], "o", ms=2.2, color=SETPOINT, zorder=4)[0]
        self.title = ax.set_title("", fontsize=9)
        ax.set_xlim(*self.limits[:2])
        ax.set_ylim(*self.limits[2:])

    @property
    def artists(self) -> list:
        """The artists :meth:`update` changes (for blitting)."""
        arts = [self.curve, self.path, self.trails, self.robots, self.points, self.title]
        return [a for a in arts if a is not None]

    def update(self, k: int) -> None:
        """Draw sample ``k``."""
        sim = self.sim
        t = float(sim.times[k])
        xy = sim.positions[k]
        if self.follow:
            cx, cy = xy.mean(axis=0)
            hx = 0.5 * (self.limits[1] - self.limits[0])
            hy = 0.5 * (self.limits[3] - self.limits[2])
            self.ax.set_xlim(cx - hx, cx + hx)
            self.ax.set_ylim(cy - hy, cy + hy)
        if self.curve is not None:
            c = sim.curve(t)
            self.curve.set_data(c[:, 0], c[:, 1])
        if self.path is not None:  # the leader's own path so far
            j0 = max(0, k - _samples(sim, 60.0))
            self.path.set_data(sim.positions[j0 : k + 1, 0, 0], sim.positions[j0 : k + 1, 0, 1])
        if self.trail > 0:
            j0 = max(0, k - _samples(sim, self.trail))
            stride = max(1, (k - j0) // 60)
            seg = sim.positions[j0 : k + 1 : stride]
            self.trails.set_segments(list(np.swapaxes(seg, 0, 1)))
        if self.points is not None:
            w = sim.setpoints[k]
            self.points.set_data(w[:, 0], w[:, 1])
        self.robots.set_verts(triangles(xy, sim.headings[k], self.size))
        self.title.set_text(f"t = {t:.1f} s")


def _samples(sim: Simulation, seconds: float) -> int:
    dt = float(sim.times[1] - sim.times[0]) if sim.times.size > 1 else 1.0
    return int(round(seconds / dt))


def _fit_limits(sim: Simulation) -> tuple[float, float, float, float]:
    """Limits covering the run (formations) or the flock's largest extent (flocking)."""
    P = sim.positions
    if sim.scenario == "flocking":
        rel = P - P.mean(axis=1, keepdims=True)
        half = float(np.abs(rel).max()) * 1.15 + 1.0
        return (-half, half, -half, half)
    pts = [P.reshape(-1, 2)]
    if sim.curve is not None:
        ts = np.linspace(sim.times[0], sim.times[-1], 9)
        pts += [sim.curve(float(t)) for t in ts]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.06 * float(np.max(hi - lo)) + 1e-9
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def default_title(sim: Simulation) -> str:
    """A one-line description of the run, naming the paper's section."""
    n, info = sim.states.shape[1], sim.info
    if sim.scenario == "flocking":
        return (f"Flocking (section 2.1): {n} robots, α = {info.get('alpha', '?')}, "
                f"β = {info.get('beta', '?')}, seed {info.get('seed', '?')}")
    if sim.scenario == "circle":
        return f"Circle (section 2.2): {n} robots, a = {info.get('a', '?')}"
    if sim.scenario == "ellipse":
        return (f"Moving ellipse (section 2.2): {n} robots, w = R(at) D(t) c(t), "
                "D = diag(20 + 15 sin at, 20)")
    if sim.scenario == "convoy":
        return (f"Convoy (section 2.3): leader (red) and {n - 1} followers, "
                f"d = {info.get('spacing', '?')} m along the leader's path")
    return f"{sim.scenario}: {n} robots"


def _snapshot_indices(sim: Simulation, panels: int) -> Array:
    return np.unique(np.round(np.linspace(0, sim.times.size - 1, panels)).astype(int))


def _figure_png(fig, path: Path, dpi: int, palette: bool) -> None:
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    img = Image.fromarray(rgba[:, :, :3])
    if palette:
        img = img.quantize(colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    with atomic_path(path) as tmp:
        img.save(tmp, format="PNG", optimize=True, dpi=(dpi, dpi))


def save_snapshots(
    sim: Simulation,
    path: str | Path,
    panels: int = 8,
    dpi: int = 80,
    palette: bool = True,
    title: str | None = None,
) -> Path:
    """Write ``panels`` snapshots of the run in time order (the paper's figures 2 and 3).

    Parameters
    ----------
    sim
        The run.
    path
        Output PNG.
    panels
        Number of panels (8 like the paper), laid out in two rows.
    dpi
        Resolution.
    palette
        Save as a 64-colour palette PNG (a third of the size, same look).
    title
        Figure title; default names the scenario.
    """
    path = Path(path)
    idx = _snapshot_indices(sim, panels)
    cols = int(np.ceil(len(idx) / 2)) if len(idx) > 1 else 1
    rows = int(np.ceil(len(idx) / cols))
    limits = _fit_limits(sim)
    aspect = (limits[3] - limits[2]) / (limits[1] - limits[0])
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, (3.0 * aspect + 0.3) * rows + 0.3),
                             squeeze=False, layout="constrained")
    try:
        for ax, k in zip(axes.ravel(), idx, strict=False):
            FleetView(ax, sim, None).update(int(k))
        for ax in axes.ravel()[len(idx):]:
            ax.set_visible(False)
        fig.suptitle(title or default_title(sim), fontsize=10)
        _figure_png(fig, path, dpi, palette)
    finally:
        plt.close(fig)
    return path


def save_animation(
    sim: Simulation,
    path: str | Path,
    frames: int = 100,
    fps: int = 10,
    dpi: int = 80,
) -> Path:
    """Write the run as ``path`` with suffix ``.mp4`` (if ``ffmpeg`` is found) or ``.gif``.

    Parameters
    ----------
    sim
        The run.
    path
        Output path; its suffix is replaced by the format actually written.
    frames, fps
        Number of frames (evenly spaced samples) and frame rate.
    dpi
        Resolution (figure of 5 x 4.2 inches).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    idx = np.unique(np.round(np.linspace(0, sim.times.size - 1, frames)).astype(int))
    fig, ax = plt.subplots(figsize=(5.0, 4.2), dpi=dpi)
    try:
        view = FleetView(ax, sim, None)
        view.update(int(idx[-1]))  # a title of full width before the layout
        fig.tight_layout()
        images = []
        canvas = fig.canvas
        if view.follow:  # the view moves with the flock: redraw everything
            for k in idx:
                view.update(int(k))
                canvas.draw()
                images.append(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
        else:  # fixed axes: draw them once, then only the moving artists (blitting)
            for a in view.artists:
                a.set_animated(True)
            canvas.draw()
            background = canvas.copy_from_bbox(fig.bbox)
            for k in idx:
                canvas.restore_region(background)
                view.update(int(k))
                for a in view.artists:
                    ax.draw_artist(a)
                images.append(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
    finally:
        plt.close(fig)
    return write_movie(path, images, fps)


def write_movie(path: Path, images: list[Array], fps: int) -> Path:
    """Write frames as ``path.mp4`` when ffmpeg is available, else as ``path.gif``."""
    path = Path(path)
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg:
        out = path.with_suffix(".mp4")
        try:
            _write_mp4(ffmpeg, out, images, fps)
            return out
        except (OSError, subprocess.CalledProcessError):
            pass  # fall back to a GIF
    out = path.with_suffix(".gif")
    _write_gif(out, images, fps)
    return out


def _write_gif(path: Path, images: list[Array], fps: int) -> None:
    first = Image.fromarray(images[0]).quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    rest = [Image.fromarray(im).quantize(palette=first, dither=Image.Dither.NONE)
            for im in images[1:]]
    with atomic_path(path) as tmp:
        first.save(tmp, format="GIF", save_all=True, append_images=rest,
                   duration=int(round(1000 / fps)), loop=0, optimize=False)


def _write_mp4(ffmpeg: str, path: Path, images: list[Array], fps: int) -> None:
    h, w = images[0].shape[:2]
    h2, w2 = h - h % 2, w - w % 2  # yuv420p wants even sizes
    with atomic_path(path) as tmp:
        cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{w2}x{h2}", "-r", str(fps), "-i", "-", "-an", "-vcodec", "libx264",
               "-pix_fmt", "yuv420p", "-f", "mp4", str(tmp)]
        data = b"".join(np.ascontiguousarray(im[:h2, :w2]).tobytes() for im in images)
        subprocess.run(cmd, input=data, check=True, capture_output=True)
