"""Pavings of a separator (codac's ``pave``) and the static secure zone of figure 5a."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from .footprints import Footprint
from .rounding import (
    Bounds,
    _as_poses,
    _box_bounds,
    _ivbox,
    codac_rounding,
    require_codac,
)
from .separators import sep_secure

if TYPE_CHECKING:  # pragma: no cover
    pass



# --- pavings ------------------------------------------------------------------------
def _boxes_array(boxes: list[Any]) -> np.ndarray:
    if not boxes:
        return np.zeros((0, 4))
    return np.array([_box_bounds(b) for b in boxes], dtype=float)


def _shapely_boxes(arr: np.ndarray) -> np.ndarray:
    return shapely.box(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])


@dataclass
class Paving:
    """An inner and an outer approximation of a set by boxes (a codac ``PavingInOut``).

    Attributes
    ----------
    box
        The initial box ``(xmin, ymin, xmax, ymax)``.
    eps
        The precision: undecided boxes are at most ``eps`` wide.
    inner
        ``(k, 4)`` boxes ``(xmin, ymin, xmax, ymax)`` proved inside the set.
    boundary
        ``(m, 4)`` undecided boxes; the set lies in ``inner ∪ boundary``.
    elapsed_s
        Wall time of ``codac.pave``.
    within
        A closed set known to hold the paved set (the world O for
        :func:`pave_static`): outer areas are measured inside it.
    what
        What was paved, for labels.
    """

    box: Bounds
    eps: float
    inner: np.ndarray
    boundary: np.ndarray
    elapsed_s: float = 0.0
    within: BaseGeometry | None = None
    what: str = "set"
    robots: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_inner(self) -> int:
        return int(len(self.inner))

    @property
    def n_boundary(self) -> int:
        return int(len(self.boundary))

    @property
    def inner_area(self) -> float:
        """Area of the inner boxes: a guaranteed lower bound of the set's area."""
        b = self.inner
        return float(np.sum((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]))) if len(b) else 0.0

    @property
    def boundary_area(self) -> float:
        """Area of the undecided boxes (inside ``within`` when given)."""
        b = self.boundary
        if not len(b):
            return 0.0
        if self.within is None:
            return float(np.sum((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])))
        shapely.prepare(self.within)
        return float(np.sum(shapely.area(shapely.intersection(_shapely_boxes(b), self.within))))

    @property
    def outer_area(self) -> float:
        """Area of ``inner ∪ boundary`` (inside ``within``): an upper bound of the set's area."""
        return self.inner_area + self.boundary_area

    def inner_geometry(self) -> BaseGeometry:
        """The union of the inner boxes as a shapely geometry."""
        if not len(self.inner):
            return shapely.MultiPolygon()
        return shapely.union_all(_shapely_boxes(self.inner))

    def outer_geometry(self) -> BaseGeometry:
        """The union of the inner and boundary boxes (the outer approximation)."""
        allb = np.vstack([self.inner, self.boundary])
        if not len(allb):
            return shapely.MultiPolygon()
        return shapely.union_all(_shapely_boxes(allb))


def pave(
    sep: Any,
    box: Sequence[float],
    eps: float,
    *,
    within: BaseGeometry | None = None,
    what: str = "set",
) -> Paving:
    """Pave ``box`` with the separator ``sep`` to precision ``eps`` (``codac.pave``)."""
    c = require_codac()
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps!r}")
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (x1 > x0 and y1 > y0):
        raise InputError(f"paving box {tuple(box)!r} is empty")
    with codac_rounding():
        t = time.perf_counter()
        p = c.pave(_ivbox(c, (x0, y0, x1, y1)), sep, eps)
        dt = time.perf_counter() - t
        inner = _boxes_array(p.boxes(c.PavingInOut.inner))
        bound = _boxes_array(p.boxes(c.PavingInOut.bound))
    return Paving(
        box=(x0, y0, x1, y1),
        eps=eps,
        inner=inner,
        boundary=bound,
        elapsed_s=dt,
        within=within,
        what=what,
    )


def pave_static(
    world_geom: BaseGeometry, robots: Any, d: float, eps: float, footprint: Footprint | None = None
) -> Paving:
    """Inner and outer pavings of the static secure zone (figure 5a).

    Paves ``O ∩ ⋃_i g_{a_i}^{-1}([0, d])``, the complement in O of the set of
    equation (12), over the bounding box of O widened by ``eps``.

    Parameters
    ----------
    world_geom
        The world O (metric Polygon or MultiPolygon; holes are islands).
    robots
        ``(n, 2)`` positions or ``(n, 3)`` poses (for a heading-dependent footprint).
    d
        The scope (sensor range), metres.
    eps
        Precision: undecided boxes are at most ``eps`` wide.
    footprint
        The visibility model; :class:`Disk` (equation 11) by default.

    Returns
    -------
    Paving
        ``inner`` boxes are proved secure, ``inner ∪ boundary`` holds every secure
        point of O; ``inner_area``/``outer_area`` bound the secure area.
    """
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise InputError(f"--eps must be a positive number of metres, got {eps!r}")
    poses = _as_poses(robots)
    sep = sep_secure(world_geom, poses, d, footprint)
    x0, y0, x1, y1 = world_geom.bounds
    box = (x0 - eps, y0 - eps, x1 + eps, y1 + eps)
    p = pave(sep, box, eps, within=world_geom, what="static secure zone")
    p.robots = poses[:, :2].copy()
    return p


