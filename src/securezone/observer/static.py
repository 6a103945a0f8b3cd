"""The static problem of eq. (12) on a raster: the secure zone at one sample time.

``X = O ∩ ⋂_i complement(D(a_i, d))``: :func:`observer_static` runs the guaranteed
observer for one sample (``Observer.start(T, positions)``); :func:`raster_static`
uses exact cell/disk geometry on the exact inner and outer rasters of O. Both are
guaranteed; :mod:`securezone.mission.static` cross-checks them against codac.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry.base import BaseGeometry

from ..world.grid import Grid, WorldRaster, rasterize

__all__ = ["RasterStatic", "disk_cells", "observer_static", "raster_static"]


def disk_cells(
    grid: Grid, centers: np.ndarray, d: float, *, chunk: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """Cells wholly inside some disk ``D(a_i, d)`` and cells that touch some disk.

    Exact cell geometry on the safe side: a cell is inside when its farthest corner
    is within ``d`` (with a relative 1e-12 margin inwards), and touches when its
    nearest point is within ``d`` (margin outwards). Vectorized over robots in
    chunks of ``chunk`` robots.

    Returns
    -------
    inside, touch
        Boolean masks of ``grid.shape``.
    """
    inside = np.zeros(grid.shape, dtype=bool)
    touch = np.zeros(grid.shape, dtype=bool)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    if not len(centers):
        return inside, touch
    h = grid.h
    w = int(math.ceil(d / h)) + 2
    off = np.arange(-w, w + 1)
    d2_in = d * d * (1 - 1e-12)
    d2_out = d * d * (1 + 1e-12)
    for k in range(0, len(centers), chunk):
        a = centers[k : k + chunk]
        ic, jc = grid.cell_of(a[:, 0], a[:, 1])
        ii = ic[:, None, None] + off[None, :, None]  # (n, 2w+1, 1)
        jj = jc[:, None, None] + off[None, None, :]  # (n, 1, 2w+1)
        x0 = grid.x0 + jj * h
        x1 = x0 + h
        y0 = grid.y0 + ii * h
        y1 = y0 + h
        ax = a[:, 0, None, None]
        ay = a[:, 1, None, None]
        fx = np.maximum(np.abs(x0 - ax), np.abs(x1 - ax))
        fy = np.maximum(np.abs(y0 - ay), np.abs(y1 - ay))
        nx_ = np.maximum(np.maximum(x0 - ax, ax - x1), 0.0)
        ny_ = np.maximum(np.maximum(y0 - ay, ay - y1), 0.0)
        far2 = fx * fx + fy * fy
        near2 = nx_ * nx_ + ny_ * ny_
        ii, jj = np.broadcast_arrays(ii, jj)
        ok = (ii >= 0) & (ii < grid.ny) & (jj >= 0) & (jj < grid.nx)
        m_in = ok & (far2 <= d2_in)
        m_t = ok & (near2 <= d2_out)
        inside[ii[m_in], jj[m_in]] = True
        touch[ii[m_t], jj[m_t]] = True
    return inside, touch


@dataclass(frozen=True)
class RasterStatic:
    """The raster static secure zone (figure 5a) on a grid.

    Attributes
    ----------
    world
        The exact inner/outer rasters of O.
    secure_inner
        Cells proved secure: not touching O, or wholly inside a detection disk.
    secure_outer
        Cells that may hold a secure point: not wholly inside O, or touching a disk.
    """

    world: WorldRaster
    secure_inner: np.ndarray
    secure_outer: np.ndarray

    @property
    def inner_area(self) -> float:
        """Area of O covered by the inner secure cells (m²)."""
        return self.world.area_of(self.secure_inner)

    @property
    def outer_area(self) -> float:
        """Area of O covered by the outer secure cells (m²)."""
        return self.world.area_of(self.secure_outer)


def raster_static(
    grid: Grid, world_geom: BaseGeometry, positions: np.ndarray, d: float, *, occlusion: bool = False
) -> RasterStatic:
    """The static case by exact cell geometry: complement of equation (12) on ``grid``.

    ``X`` outer = outer raster of O minus the cells wholly inside a disk; ``X`` inner
    = inner raster of O minus the cells touching a disk; the secure zone's inner and
    outer approximations are their complements. A reference for
    :func:`observer_static`, independent of the observer's code.
    """
    wr = rasterize(grid, world_geom)
    inside, touch = disk_cells(grid, positions, d)
    if occlusion:  # land blocks detection: a cell must also be wholly visible (issue 17)
        inside = _visible_cells(grid, world_geom, positions, d)
    return RasterStatic(world=wr, secure_inner=~wr.outer | inside, secure_outer=~wr.inner | touch)


def _visible_cells(grid: Grid, world_geom: BaseGeometry, positions: np.ndarray, d: float) -> np.ndarray:
    """Cells wholly inside some disk and wholly visible from its centre (shadow wedges)."""
    from ..observer.visibility import Coast, seen_cells

    coast = Coast.from_geometry(world_geom, max(d, 16 * grid.h))
    out = np.zeros(grid.shape, bool)
    h = grid.h
    m = int(math.ceil(d / h)) + 2
    n = 2 * m + 1
    ii, jj = np.mgrid[0:n, 0:n]
    for a in np.asarray(positions, float).reshape(-1, 2):
        ic, jc = grid.cell_of(np.array([a[0]]), np.array([a[1]]))
        i0, j0 = int(ic[0]) - m, int(jc[0]) - m
        coast.estamp[-1] += 1
        vis = seen_cells(a[0], a[1], d, 0.0, grid.x0, grid.y0, h, i0, j0, n, n, *coast.args(),
                         coast.estamp, int(coast.estamp[-1]))
        xl = grid.x0 + (j0 + jj) * h
        yb = grid.y0 + (i0 + ii) * h
        fx = np.maximum(np.abs(xl - a[0]), np.abs(xl + h - a[0]))
        fy = np.maximum(np.abs(yb - a[1]), np.abs(yb + h - a[1]))
        vis &= fx * fx + fy * fy <= d * d * (1 - 1e-12)
        gi, gj = i0 + ii, j0 + jj
        ok = vis & (gi >= 0) & (gi < grid.ny) & (gj >= 0) & (gj < grid.nx)
        out[gi[ok], gj[ok]] = True
    return out


def observer_static(
    grid: Grid,
    world_geom: BaseGeometry,
    positions: np.ndarray,
    d: float,
    *,
    t: float = 0.0,
    scale_min: float = 1.0,
    scale_max: float = 1.0,
    footprints: list | None = None,
    occlusion: bool = False,
) -> RasterStatic:
    """The static case from the guaranteed raster observer: one ``Observer.start(t, positions)``.

    After its first sample the observer holds ``X(t0) = O`` minus what is seen at
    ``t0``, the set of equation (12); its ``secure_inner``/``secure_outer`` are the
    inner and outer approximations of the static secure zone (cells of O).
    """
    from ..observer.bound import Observer, ObserverSettings
    from ..observer.visibility import occlusion_for

    wr = rasterize(grid, world_geom)
    settings = ObserverSettings(
        detection_range=d, intruder_speed=0.0, scale_min=scale_min, scale_max=scale_max,
        occlusion=occlusion_for(world_geom, d, grid.h, occlusion),
    )
    obs = Observer(wr, settings)
    obs.start(t, positions, footprints=footprints)
    return RasterStatic(world=wr, secure_inner=obs.secure_inner(), secure_outer=obs.secure_outer())


# --- the cross-check ------------------------------------------------------------------
