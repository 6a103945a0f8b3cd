"""The paper's plain raster observer (eq. 2 with OpenCV) -- **NOT guaranteed**.

This is the reference for speed and for the accuracy comparison, kept as the paper
describes it (section 4.1: "the erosion and the dilatation are taken from OpenCV"):

- cells are treated as **points**, their centres: a cell is in O when its centre is,
  and a cell is seen when its centre lies in a detection disk;
- the dilation ``X(t - dt) + dt·F`` of eq. (2) is ``cv2.dilate`` with the elliptic kernel
  ``cv2.MORPH_ELLIPSE`` of size ``2r + 1``, ``r = round(vbar·dt / h)`` (halves rounded up);
- the secure zone is ``S = O \\ X`` (eq. 3), on the same points.

Why it is not guaranteed
------------------------
- A cell whose centre is in a disk is declared seen although part of the cell lies
  outside the disk, where an intruder may hide; a cell whose centre is outside O is
  dropped from X although part of it may be in O.
- ``round(vbar·dt / h)`` is **0** when ``vbar·dt < h/2``: X is then not dilated at all and
  the intruder is treated as standing still, however many steps pass. When ``r >= 1``
  the speed of the front is ``r·h/dt`` instead of ``vbar`` (too slow when rounded
  down, too fast when rounded up) and ``MORPH_ELLIPSE`` is not the Euclidean disk
  (for ``r = 2`` its rows have half-widths ``0, 2, 2, 2, 0``).
- Only the centre-point picture is computed: there is no outer approximation.

The guaranteed observer is :class:`securezone.observer.Observer`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, Protocol

import cv2
import numpy as np

from securezone.world.grid import Grid, WorldRaster

__all__ = ["BaselineObserver", "baseline_loop", "ellipse_kernel", "kernel_radius"]


class _Settings(Protocol):
    """What the baseline reads from :class:`securezone.observer.ObserverSettings`."""

    range: float
    intruder_speed: float


def kernel_radius(vbar_dt: float, h: float) -> int:
    """The paper's dilation radius in whole cells: ``round(vbar·dt / h)``, halves up.

    Returns 0 when ``vbar·dt < h / 2``: then the baseline does not dilate at all.
    """
    return int(math.floor(vbar_dt / h + 0.5))


_KERNELS: dict[int, np.ndarray] = {}


def ellipse_kernel(r: int) -> np.ndarray:
    """``cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2r+1, 2r+1))``, cached."""
    k = _KERNELS.get(r)
    if k is None:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        _KERNELS[r] = k
    return k


def _check_positions(positions) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"positions must be an (n, 2) array, got shape {p.shape}")
    return p


def centres_in_disks(grid: Grid, positions: np.ndarray, radius: float) -> np.ndarray:
    """Cells whose centre lies in a closed disk of ``radius`` around a position.

    Parameters
    ----------
    grid
        The grid.
    positions
        ``(n, 2)`` robot positions in metres.
    radius
        Disk radius in metres (nothing is seen when ``radius < 0``).

    Returns
    -------
    numpy.ndarray
        Boolean mask of shape ``grid.shape``.
    """
    seen = np.zeros(grid.shape, dtype=bool)
    if radius < 0:
        return seen
    h = grid.h
    for x, y in _check_positions(positions):
        j0 = max(int(math.floor((x - radius - grid.x0) / h - 0.5)), 0)
        j1 = min(int(math.ceil((x + radius - grid.x0) / h - 0.5)) + 1, grid.nx)
        i0 = max(int(math.floor((y - radius - grid.y0) / h - 0.5)), 0)
        i1 = min(int(math.ceil((y + radius - grid.y0) / h - 0.5)) + 1, grid.ny)
        if j0 >= j1 or i0 >= i1:
            continue
        xc = grid.x0 + (np.arange(j0, j1) + 0.5) * h - x
        yc = grid.y0 + (np.arange(i0, i1) + 0.5) * h - y
        seen[i0:i1, j0:j1] |= yc[:, None] ** 2 + xc[None, :] ** 2 <= radius * radius
    return seen


def _draw_disks_cv2(
    x: np.ndarray, positions: np.ndarray, d: float, h: float, x0: float, y0: float
) -> None:
    """Paint 0 on ``x`` in the disks, with ``cv2.circle`` at whole-pixel precision.

    The centre and the radius are rounded to whole pixels (``shift = 0``): OpenCV then
    fills exactly the pixels whose centre is in the rounded disk. (With sub-pixel
    ``shift`` it fills pixels up to about 0.7 pixel outside the disk.)
    """
    rad = int(round(d / h))
    if d < 0:
        return
    for px, py in positions:
        cu = int(round((px - x0) / h - 0.5))
        cv = int(round((py - y0) / h - 0.5))
        cv2.circle(x, (cu, cv), rad, 0, thickness=-1, lineType=cv2.LINE_8)


def baseline_loop(
    world_mask_uint8: np.ndarray,
    positions_by_time: Sequence[np.ndarray],
    times: Sequence[float],
    d: float,
    vbar: float,
    h: float,
    x0: float,
    y0: float,
) -> np.ndarray:
    """The paper's observer as a bare OpenCV loop: the reference for speed. NOT guaranteed.

    ``X(t_0) = O`` minus the disks; then, per sample time, ``X = dilate(X, ellipse(r))``
    (skipped when ``r = round(vbar·dt/h) = 0``), ``X &= O``, and the disks painted 0 with
    ``cv2.circle`` (centre and radius rounded to whole pixels).

    Parameters
    ----------
    world_mask_uint8
        ``(ny, nx)`` uint8 raster of O, nonzero where the cell centre is in O.
    positions_by_time
        One ``(n_k, 2)`` array of robot positions (metres) per sample time.
    times
        Sample times (seconds), strictly increasing.
    d, vbar
        Detection range (m) and intruder speed bound (m/s).
    h, x0, y0
        Cell side and lower-left corner of the grid (cell ``(i, j)`` is
        ``[x0 + j h, x0 + (j+1) h] x [y0 + i h, y0 + (i+1) h]``).

    Returns
    -------
    numpy.ndarray
        uint8 raster of X at the last sample time (1 = an intruder may be there).
    """
    if len(times) != len(positions_by_time) or len(times) == 0:
        raise ValueError("need one positions array per sample time, and at least one time")
    world = (np.asarray(world_mask_uint8) != 0).astype(np.uint8)
    x = world.copy()
    tmp = np.empty_like(x)
    _draw_disks_cv2(x, _check_positions(positions_by_time[0]), d, h, x0, y0)
    for k in range(1, len(times)):
        dt = float(times[k]) - float(times[k - 1])
        if not dt > 0:
            raise ValueError(f"sample times must increase strictly: {times[k - 1]} then {times[k]}")
        r = kernel_radius(vbar * dt, h)
        if r > 0:
            cv2.dilate(x, ellipse_kernel(r), dst=tmp)
            cv2.bitwise_and(tmp, world, dst=x)
        _draw_disks_cv2(x, _check_positions(positions_by_time[k]), d, h, x0, y0)
    return x


class BaselineObserver:
    """The paper's observer on cell centres (eqs. 2-3 with OpenCV). NOT guaranteed.

    Same interface as :class:`securezone.observer.Observer` for ``start``, ``update``,
    ``possible``, ``secure_inner`` and ``secure_area``; see the module docstring for
    why its secure zone may hold cells where an intruder can be.

    Parameters
    ----------
    world_raster
        The world on its grid (:func:`securezone.world.grid.rasterize`).
    settings
        An :class:`~securezone.observer.ObserverSettings` (reads ``range``,
        ``intruder_speed`` and, if present, ``position_error``, which shrinks the disks
        to radius ``range - position_error``).
    world_mask
        Cells whose centre is in O. Default: ``world_raster.fraction >= 0.5``, which is
        the centre rule exactly for every cell crossed by a single straight edge of O
        (a square is symmetric about its centre) and close to it elsewhere.
    draw
        ``"exact"``: a cell is seen iff its centre is in the disk (default);
        ``"opencv"``: disks drawn with ``cv2.circle`` at whole-pixel precision, exactly as
        :func:`baseline_loop` does.
    """

    def __init__(
        self,
        world_raster: WorldRaster,
        settings: _Settings,
        *,
        world_mask: np.ndarray | None = None,
        draw: Literal["exact", "opencv"] = "exact",
    ) -> None:
        self.world_raster = world_raster
        self.grid = world_raster.grid
        self.settings = settings
        if world_mask is None:
            world_mask = world_raster.fraction >= 0.5
        world_mask = np.asarray(world_mask, dtype=bool)
        if world_mask.shape != self.grid.shape:
            raise ValueError(f"world_mask has shape {world_mask.shape}, grid {self.grid.shape}")
        if draw not in ("exact", "opencv"):
            raise ValueError(f"draw must be 'exact' or 'opencv', got {draw!r}")
        self.draw = draw
        self._world = world_mask.astype(np.uint8)
        self._radius = float(settings.detection_range) - float(getattr(settings, "position_error", 0.0))
        self._vbar = float(settings.intruder_speed)
        self._x: np.ndarray | None = None
        self._tmp = np.empty_like(self._world)
        self.t: float | None = None

    # --- steps ------------------------------------------------------------------------
    def _remove_seen(self, positions) -> None:
        assert self._x is not None
        p = _check_positions(positions)
        if self.draw == "exact":
            seen = centres_in_disks(self.grid, p, self._radius)
            self._x[seen] = 0
        else:
            g = self.grid
            _draw_disks_cv2(self._x, p, self._radius, g.h, g.x0, g.y0)

    def start(self, t0: float, positions) -> None:
        """``X(t_0) = O`` minus the cells whose centre is seen at ``t_0``."""
        self._x = self._world.copy()
        self.t = float(t0)
        self._remove_seen(positions)

    def update(self, t: float, positions) -> None:
        """One step of eq. (2): dilate by ``round(vbar·dt/h)`` cells, ``∩ O``, minus disks."""
        if self._x is None or self.t is None:
            raise RuntimeError("call start() before update()")
        dt = float(t) - self.t
        if not dt > 0:
            raise ValueError(f"sample times must increase strictly: {self.t} then {t}")
        r = kernel_radius(self._vbar * dt, self.grid.h)
        if r > 0:
            cv2.dilate(self._x, ellipse_kernel(r), dst=self._tmp)
            cv2.bitwise_and(self._tmp, self._world, dst=self._x)
        self._remove_seen(positions)
        self.t = float(t)

    # --- results ----------------------------------------------------------------------
    def possible(self) -> np.ndarray:
        """X: cells (centres) where an undetected intruder may be, as the baseline sees it."""
        if self._x is None:
            raise RuntimeError("call start() first")
        return self._x.astype(bool)

    def secure_inner(self) -> np.ndarray:
        """The baseline's secure cells: centre in O and not in X (NOT guaranteed)."""
        return self._world.astype(bool) & ~self.possible()

    def secure_area(self) -> float:
        """Area in m² of ``O ∩`` the secure cells (the cells' true overlap with O)."""
        return self.world_raster.area_of(self.secure_inner())
