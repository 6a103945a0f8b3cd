"""The static case (eq. 12, figure 5a) as a use case: raster against codac.

Two independent guaranteed methods compute the secure zone at one sample time: the
raster (:mod:`securezone.observer.static`) and codac's separators and paving
(:func:`securezone.interval.pave_static`). The raster's inner secure zone must lie
inside codac's outer paving and codac's inner paving inside the raster's outer
approximation; :func:`static_case` returns both and that cross-check.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..observer.static import RasterStatic, observer_static, raster_static
from ..world.grid import Grid, default_cell, mask_to_geometry

__all__ = ["CrossCheck", "RASTERS", "StaticCase", "cross_check", "positions_at", "static_case"]

#: Relative tolerance of the containment checks (floating-point noise in GEOS).
CHECK_RTOL = 1e-9
#: Raster sides of the cross-check.
RASTERS = ("observer", "exact")


@dataclass(frozen=True)
class CrossCheck:
    """Raster against codac on the static secure zone in O.

    ``raster_outside_codac`` is the area of the raster's inner secure zone (in O)
    outside codac's outer paving; ``codac_outside_raster`` the area of codac's inner
    paving outside the raster's outer approximation. Both must be zero (up to
    ``tolerance``).
    """

    raster_inner: float
    raster_outer: float
    codac_inner: float
    codac_outer: float
    raster_outside_codac: float
    codac_outside_raster: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return (
            self.raster_outside_codac <= self.tolerance
            and self.codac_outside_raster <= self.tolerance
        )

    def as_dict(self) -> dict:
        return {
            "raster_inner_area_m2": self.raster_inner,
            "raster_outer_area_m2": self.raster_outer,
            "codac_inner_area_m2": self.codac_inner,
            "codac_outer_area_m2": self.codac_outer,
            "raster_inner_outside_codac_outer_m2": self.raster_outside_codac,
            "codac_inner_outside_raster_outer_m2": self.codac_outside_raster,
            "tolerance_m2": self.tolerance,
            "ok": self.ok,
        }


def cross_check(raster: RasterStatic, paving, world_geom: BaseGeometry) -> CrossCheck:
    """Check raster inner ⊆ codac outer and codac inner ⊆ raster outer (exact geometry)."""
    grid = raster.world.grid
    r_in = shapely.intersection(mask_to_geometry(grid, raster.secure_inner), world_geom)
    r_out = mask_to_geometry(grid, raster.secure_outer)
    c_in = paving.inner_geometry()
    c_out = paving.outer_geometry()
    v1 = float(shapely.difference(r_in, c_out).area) if not r_in.is_empty else 0.0
    v2 = float(shapely.difference(c_in, r_out).area) if not c_in.is_empty else 0.0
    return CrossCheck(
        raster_inner=raster.inner_area,
        raster_outer=raster.outer_area,
        codac_inner=paving.inner_area,
        codac_outer=paving.outer_area,
        raster_outside_codac=v1,
        codac_outside_raster=v2,
        tolerance=CHECK_RTOL * max(float(world_geom.area), 1.0),
    )


RASTERS = ("observer", "exact")




def positions_at(tracks, t: float, world) -> np.ndarray:
    from ..io.sampling import sample_index

    times = tracks.times
    k = sample_index(times, t, tracks.path)
    rows = np.flatnonzero(tracks.t == times[k])
    x, y = tracks.x[rows], tracks.y[rows]
    if tracks.geographic:
        if not world.frame.geographic:
            raise InputError(
                "the tracks are lon/lat but the world is metric: give --world as a lon/lat GeoJSON",
                tracks.path,
            )
        x, y = world.frame.to_metric(x, y)
    elif world.frame.geographic:
        raise InputError("the tracks are metric (x,y) but the world file is lon/lat", tracks.path)
    pos = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    x0, y0, x1, y1 = world.bounds
    out = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if out.any():
        r = rows[int(np.argmax(out))]
        line = int(tracks.lines[r]) if tracks.lines is not None else None
        raise InputError(
            f"robot {tracks.robot[r]} at t={times[k]:g} is outside the world's bounding box "
            f"{tuple(round(v, 3) for v in world.bounds)}",
            tracks.path,
            line,
        )
    return pos




@dataclass(frozen=True)
class StaticCase:
    """Both sides of the static case and their cross-check (:func:`static_case`)."""

    raster: RasterStatic
    paving: object
    check: CrossCheck
    positions: np.ndarray
    #: the range both sides used: ``d`` times the frame's smallest scale factor, so that
    #: a geodesic disk of radius d holds the metric disk (1 in a metric world)
    range_used_m: float
    eps_m: float
    raster_method: str
    raster_elapsed_s: float

    def summary(self, t: float, range_m: float, world_area_m2: float, occlusion: bool) -> dict:
        """What ``static.json`` holds."""
        check, paving, grid = self.check, self.paving, self.raster.world.grid
        return {
            "time": float(t),
            "robots": int(len(self.positions)),
            "range_m": float(range_m),
            "range_used_m": float(self.range_used_m),
            "world_area_m2": float(world_area_m2),
            "cell_m": float(grid.h),
            "eps_m": float(self.eps_m),
            "occlusion": bool(occlusion),
            "raster": {"method": self.raster_method, "inner_area_m2": check.raster_inner,
                       "outer_area_m2": check.raster_outer, "grid": [int(grid.ny), int(grid.nx)],
                       "elapsed_s": self.raster_elapsed_s},
            "codac": {"inner_area_m2": check.codac_inner, "outer_area_m2": check.codac_outer,
                      "inner_boxes": paving.n_inner, "boundary_boxes": paving.n_boundary,
                      "elapsed_s": paving.elapsed_s},
            "disagreement": {
                "raster_inner_outside_codac_outer_m2": check.raster_outside_codac,
                "codac_inner_outside_raster_outer_m2": check.codac_outside_raster,
                "tolerance_m2": check.tolerance, "ok": check.ok},
            "gap": {"codac_inner_minus_raster_inner_m2": check.codac_inner - check.raster_inner,
                    "raster_outer_minus_codac_outer_m2": check.raster_outer - check.codac_outer},
        }


def static_case(
    world,
    positions: np.ndarray,
    d: float,
    cell: float | None = None,
    eps: float | None = None,
    *,
    raster: str = "observer",
    occlusion: bool = False,
    t: float = 0.0,
) -> StaticCase:
    """Raster (``"observer"`` or ``"exact"``), codac paving and their cross-check (eq. 12).

    Parameters
    ----------
    world
        A :class:`~securezone.world.World` (its frame's smallest scale factor shrinks
        the range, on the safe side) or a metric shapely geometry.
    positions
        (n, 2) robot positions in the world's metric frame at time ``t``.
    d
        Detection range (m).
    cell, eps
        Raster cell and codac precision (m); default
        :func:`securezone.world.grid.default_cell` (as ``observe``) and ``cell``.
    raster
        ``"observer"`` (the guaranteed observer's first sample) or ``"exact"``.
    occlusion
        Land blocks detection on both sides: the raster's shadow wedges, codac's
        ``SepVisible`` (:class:`securezone.interval.LineOfSight`).
    """
    from .. import interval

    geom = getattr(world, "geometry", world)
    frame = getattr(world, "frame", None)
    scale_min = float(frame.scale_min) if frame is not None else 1.0
    scale_max = float(frame.scale_max) if frame is not None else 1.0
    if not (math.isfinite(d) and d > 0):
        raise InputError(f"--range must be a positive number of metres, got {d:g}")
    if raster not in RASTERS:
        raise InputError(f"--raster {raster!r}: choose one of {', '.join(RASTERS)}")
    d_eff = d * scale_min  # a geodesic disk holds the metric disk of this radius
    cell = default_cell(d, geom.area) if cell is None else float(cell)
    eps = cell if eps is None else float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps:g}")
    perim = float(geom.length) + len(positions) * 2 * math.pi * d_eff
    if perim / eps > 2e6:
        raise InputError(
            f"--eps {eps:g} m would need about {perim / eps:.2g} boundary boxes; use --eps "
            f"{perim / 2e6:.3g} or more"
        )
    if not interval.have_codac():
        interval.require_codac()  # raises CodacMissingError with the install command
    t0 = time.perf_counter()
    grid = Grid.covering(geom.bounds, cell)
    if raster == "observer":
        rs = observer_static(grid, geom, positions, d, t=t, scale_min=scale_min,
                             scale_max=scale_max, occlusion=occlusion)
    else:
        rs = raster_static(grid, geom, positions, d_eff, occlusion=occlusion)
    elapsed = time.perf_counter() - t0
    fp = interval.LineOfSight(geom) if occlusion else None
    paving = interval.pave_static(geom, positions, d_eff, eps, fp)
    return StaticCase(raster=rs, paving=paving, check=cross_check(rs, paving, geom),
                      positions=np.asarray(positions, float), range_used_m=d_eff, eps_m=eps,
                      raster_method=raster, raster_elapsed_s=elapsed)
