"""An independent oracle for the observer of eq. (2): the same recursion in vector geometry.

Nothing here comes from :mod:`securezone.observer` (nor from :mod:`securezone.world.grid`):
the recursion runs on shapely polygons, and cell masks are turned into polygons by
code of this module, so that a bug in the code under test cannot hide in its judge.

The recursion (paper eqs. 2, 3, 11, 12, with ``F(x) = D(0, vbar)``)::

    X_0 = O \\ U_0,     X_k = (O ∩ (X_{k-1} ⊕ D(0, vbar (t_k - t_{k-1})))) \\ U_k,
    S_k = O \\ X_k,     U_k = union of the closed disks D(a_i(t_k), d).

How the polygons bias the comparison
------------------------------------
Shapely approximates arcs by chords with ``quad_segs`` segments per quarter circle
(here ``>= 32``), vertices *on* the circle, so every arc is **inscribed**:

- a detection disk polygon lies inside the disk, at most ``d (1 - cos(π / (4 q)))``
  inside (``3.0e-4 d`` for ``q = 32``): the oracle sees slightly less, its X is a little
  too large and its S a little too small near disk rims. A correct observer may then
  report slivers outside the oracle's S: false violations, of relative area about
  ``π² / (6 (4q)²) ≈ 4e-4`` of the disks' rim cells, i.e. far below 0.1% of S;
- a buffer ``X ⊕ D(0, r)`` has its round joins inscribed too; GEOS rounds the number
  of fillet segments to the nearest integer, so a chord may span up to 1.5 times
  ``π / (2 q)`` and the join is at most ``r (1 - cos(3π / (8 q)))`` short (``6.8e-4 r``
  for ``q = 32``): the oracle's X grows slightly too slowly and its S is a little too
  large. Over k steps this lag is at most the front's path length times that factor.
  It hides real violations thinner than the lag and inflates the missed band by as
  much;
- GEOS simplifies buffer input (shallow concavities under 1% of ``r``), which can push
  the buffer out by up to that depth in concave parts of X: slightly too large X.

Both signs occur, which is why the comparison allows a violation area of 0.1% of
the oracle's secure area instead of 0. ``mode="outer"`` (disks circumscribed,
buffers inscribed) and ``mode="inner"`` (disks inscribed, buffers circumscribed)
shift every arc to one side, so that ``S_inner ⊆ S_true ⊆ S_outer`` up to the GEOS
simplification; ``mode="plain"`` is shapely's default polygons.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

Mode = Literal["plain", "inner", "outer"]


def circumscribe(quad_segs: int, *, joins: bool = False) -> float:
    """Factor by which an arc polygon's radius must grow to contain its circle.

    A point's buffer has ``4 q`` equal chords, ``π / (2 q)`` each, whose midpoints are
    ``cos(π / (4 q))`` of the radius from the centre. In the round joins of a polygon's
    buffer GEOS uses ``round(angle / (π / (2 q)))`` chords, so one chord may span up to
    ``1.5 π / (2 q)`` (``joins=True``).
    """
    half = (1.5 if joins else 1.0) * math.pi / (4 * quad_segs)
    return (1.0 + 1e-9) / math.cos(half)  # 1e-9: chords tangent to the circle, not on it


def disks(points: np.ndarray, radius: float, quad_segs: int) -> BaseGeometry:
    """Union of closed disk polygons of ``radius`` around ``points`` (``(n, 2)``)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 0 or radius <= 0:
        return shapely.Polygon()
    return shapely.union_all(shapely.buffer(shapely.points(p), radius, quad_segs=quad_segs))


@dataclass
class Oracle:
    """The recursion of eq. (2) on polygons, stepped like the observer under test.

    Parameters
    ----------
    world
        The world O (a Polygon or MultiPolygon, metric).
    d
        Detection range (m).
    vbar
        Intruder speed bound (m/s).
    quad_segs
        Segments per quarter circle of every arc (``>= 32``).
    mode
        ``"plain"``: shapely's inscribed arcs; ``"inner"``: a secure zone inside the true
        one (disks inscribed, buffers circumscribed); ``"outer"``: one containing it.
    """

    world: BaseGeometry
    d: float
    vbar: float
    quad_segs: int = 32
    mode: Mode = "plain"
    X: BaseGeometry = field(default=None, init=False)  # type: ignore[assignment]
    t: float | None = field(default=None, init=False)
    k: int = field(default=-1, init=False)

    def __post_init__(self) -> None:
        if self.quad_segs < 32:
            raise ValueError("the oracle needs at least 32 segments per quarter circle")
        if self.mode not in ("plain", "inner", "outer"):
            raise ValueError(f"unknown mode {self.mode!r}")
        self._disk_scale = circumscribe(self.quad_segs) if self.mode == "outer" else 1.0
        self._buffer_scale = (
            circumscribe(self.quad_segs, joins=True) if self.mode == "inner" else 1.0
        )
        shapely.prepare(self.world)

    def _seen(self, positions) -> BaseGeometry:
        return disks(positions, self.d * self._disk_scale, self.quad_segs)

    def start(self, t0: float, positions) -> None:
        """``X_0 = O`` minus the disks at ``t0``."""
        self.X = shapely.difference(self.world, self._seen(positions))
        self.t = float(t0)
        self.k = 0

    def update(self, t: float, positions) -> None:
        """``X_k = (O ∩ (X_{k-1} ⊕ D(0, vbar·dt)))`` minus the disks at ``t``."""
        if self.t is None:
            raise RuntimeError("call start() first")
        dt = float(t) - self.t
        if not dt > 0:
            raise ValueError(f"sample times must increase strictly: {self.t} then {t}")
        r = self.vbar * dt * self._buffer_scale
        grown = shapely.buffer(self.X, r, quad_segs=self.quad_segs) if r > 0 else self.X
        grown = shapely.intersection(self.world, grown)
        self.X = shapely.difference(grown, self._seen(positions))
        self.t = float(t)
        self.k += 1

    def secure(self) -> BaseGeometry:
        """The secure zone ``S = O \\ X`` (eq. 3)."""
        return shapely.difference(self.world, self.X)


def run(
    world: BaseGeometry,
    times: Sequence[float],
    positions: Sequence[np.ndarray],
    d: float,
    vbar: float,
    *,
    quad_segs: int = 32,
    mode: Mode = "plain",
    keep: Sequence[int] | None = None,
) -> dict[int, BaseGeometry]:
    """Run the oracle over all sample times; return ``{step: S}`` for the steps in ``keep``.

    ``keep`` defaults to the last step only.
    """
    n = len(times)
    want = {n - 1} if keep is None else {k % n for k in keep}
    o = Oracle(world, d, vbar, quad_segs=quad_segs, mode=mode)
    out: dict[int, BaseGeometry] = {}
    for k in range(n):
        if k == 0:
            o.start(times[0], positions[0])
        else:
            o.update(times[k], positions[k])
        if k in want:
            out[k] = o.secure()
    return out


# --- cells back to polygons, independently of securezone.world.grid -------------------------
def cells_to_geometry(mask: np.ndarray, x0: float, y0: float, h: float) -> BaseGeometry:
    """Union of the closed cell squares ``[x0 + j h, x0 + (j+1) h] x [y0 + i h, ...]``.

    Each row's runs of cells become one rectangle; GEOS unions the rectangles.
    """
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return shapely.Polygon()
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    diff = np.diff(padded, axis=1)
    rows, starts = np.nonzero(diff == 1)
    _, ends = np.nonzero(diff == -1)
    rects = shapely.box(x0 + starts * h, y0 + rows * h, x0 + ends * h, y0 + (rows + 1) * h)
    return shapely.union_all(rects)


@dataclass(frozen=True)
class Comparison:
    """A reported cell set against the oracle's secure zone ``S`` (areas in m²).

    Attributes
    ----------
    oracle_area, perimeter
        Area and boundary length of ``S`` (outer rings and holes).
    reported_area
        Area of ``O ∩`` the reported cells.
    violation
        Area of the reported cells (within O) outside ``S``.
    missed
        Area of ``S`` not covered by the reported cells.
    h
        Cell side.
    """

    oracle_area: float
    perimeter: float
    reported_area: float
    violation: float
    missed: float
    h: float

    @property
    def violation_pct(self) -> float:
        """Violation as a percentage of the oracle's secure area."""
        return 100.0 * self.violation / self.oracle_area if self.oracle_area > 0 else 0.0

    @property
    def band(self) -> float:
        """Missed band width in cells: missed area / perimeter / h."""
        return self.missed / self.perimeter / self.h if self.perimeter > 0 else 0.0

    @property
    def excess(self) -> float:
        """Reported area beyond ``S``, as a band in cells (for outer approximations)."""
        if self.perimeter <= 0:
            return 0.0
        return self.violation / self.perimeter / self.h


def compare(
    mask: np.ndarray, x0: float, y0: float, h: float, world: BaseGeometry, secure: BaseGeometry
) -> Comparison:
    """Measure a cell mask against the oracle's secure zone ``secure`` (``⊆ world``)."""
    cells = cells_to_geometry(mask, x0, y0, h)
    reported = shapely.intersection(cells, world)
    return Comparison(
        oracle_area=float(secure.area),
        perimeter=float(secure.length),
        reported_area=float(reported.area),
        violation=float(shapely.difference(reported, secure).area),
        missed=float(shapely.difference(secure, cells).area),
        h=h,
    )
