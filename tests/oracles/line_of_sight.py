"""An independent line-of-sight oracle (issue 17): what a robot sees when land blocks it.

Nothing here comes from :mod:`securezone`. The visible part of the detection disk of a
robot at ``a`` is computed in vector geometry as

    V(a) = D(a, d)  minus  the union over *every* edge e of the world's boundary of the
           shadow polygon of e from a (the points x with [a, x] crossing e),

so a point of O is in V(a) exactly when its segment to ``a`` crosses no coast edge (the
closed-disk polygon is inscribed, as in ``oracle.py``). Each shadow polygon is the edge,
its two rays from ``a`` and a far chain of points outside the disk; the shadows are
exact polygons (no arcs), so "no cell reported seen inside a shadow" can be checked
with zero tolerance.

The worlds of issue 17 (a convex island, a thin peninsula, a ria behind a cape, an
archipelago of small islands) and their robot tracks live here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from . import observer as orc


def edges(world: BaseGeometry) -> np.ndarray:
    """``(m, 4)`` ends of every edge of the world's boundary (all rings)."""
    rings = shapely.get_rings(shapely.get_parts(world))
    out = []
    for r in rings:
        c = shapely.get_coordinates(r)
        out.append(np.hstack([c[:-1], c[1:]]))
    return np.vstack(out)


def shadow(a: np.ndarray, e: np.ndarray, far: float) -> BaseGeometry | None:
    """Polygon of the points behind edge ``e = (px, py, qx, qy)`` seen from ``a``,
    out to at least ``far`` from ``a`` (``None`` when ``a`` is on the edge's line)."""
    p = e[:2] - a
    q = e[2:] - a
    cr = p[0] * q[1] - p[1] * q[0]
    if abs(cr) <= 1e-12 * (np.dot(p, p) + np.dot(q, q)):
        return None
    tp = math.atan2(p[1], p[0])
    tq = math.atan2(q[1], q[0])
    sweep = (tq - tp + math.pi) % (2 * math.pi) - math.pi  # signed, |sweep| < pi
    n = max(int(math.ceil(abs(sweep) / (math.pi / 16))), 1)
    radius = (far + math.hypot(*p) + math.hypot(*q)) / math.cos(math.pi / 32)
    ang = tq - sweep * np.linspace(0.0, 1.0, n + 1)  # from q back to p
    chain = a + radius * np.c_[np.cos(ang), np.sin(ang)]
    return shapely.Polygon(np.vstack([e[:2], e[2:], chain]))


def shadows(world_edges: np.ndarray, a: np.ndarray, d: float) -> BaseGeometry:
    """Union of the shadows from ``a`` of the edges within ``d`` of ``a``."""
    a = np.asarray(a, float)
    p = world_edges[:, :2]
    u = world_edges[:, 2:] - p
    t = np.clip(np.einsum("ij,ij->i", a - p, u) / np.maximum(np.einsum("ij,ij->i", u, u), 1e-300), 0, 1)
    dist = np.hypot(*(p + t[:, None] * u - a).T)
    polys = [shadow(a, e, d) for e in world_edges[dist <= d]]
    polys = [s for s in polys if s is not None]
    return shapely.union_all(polys) if polys else shapely.Polygon()


def visible(world_edges: np.ndarray, a, d: float, quad_segs: int = 32) -> BaseGeometry:
    """``V(a)``: the disk of radius ``d`` minus the shadows of every edge."""
    disk = shapely.Point(a).buffer(d, quad_segs=quad_segs)
    return shapely.difference(disk, shadows(world_edges, a, d))


#: grid (metres) to which ``LineOfSightOracle(regular=True)`` snaps X after each step
REGULAR_GRID_M = 1e-6


@dataclass
class LineOfSightOracle(orc.Oracle):
    """The recursion of eq. (2) of ``oracle.py`` with the line-of-sight footprints.

    ``regular=True`` snaps X to a grid of ``REGULAR_GRID_M`` after each step. GEOS leaves
    parts of ``O - V`` of zero width (spikes on a polygon and separate lines, area
    ~1e-9 m²) along boundaries that X shares with a visible polygon, e.g. a coast edge
    that faces the robot; no intruder can be there (the points lie in the closed
    visible set), but buffered by vbar dt at the next step they become a region of X,
    and then "violations" of whole cells. Snapping collapses them (it moves X by at most
    a micrometre; measured: 7e-5 m² of area over a whole run's X).
    """

    regular: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._edges = edges(self.world)

    def start(self, t0: float, positions) -> None:
        super().start(t0, positions)
        if self.regular:
            self.X = shapely.set_precision(self.X, REGULAR_GRID_M)

    def update(self, t: float, positions) -> None:
        super().update(t, positions)
        if self.regular:
            self.X = shapely.set_precision(self.X, REGULAR_GRID_M)

    def _seen(self, positions) -> BaseGeometry:
        p = np.asarray(positions, float).reshape(-1, 2)
        parts = [visible(self._edges, a, self.d * self._disk_scale, self.quad_segs) for a in p]
        return shapely.union_all(parts) if parts else shapely.Polygon()


# --- the worlds of issue 17 (metric, metres) -------------------------------------------
BOX = (0.0, 0.0, 3000.0, 2000.0)


def world(name: str) -> BaseGeometry:
    """A test world: the box ``BOX`` of sea minus the land of ``name``."""
    sea = shapely.box(*BOX)
    if name == "island":  # a convex island (an octagon) in open water
        land = shapely.Point(1500, 1000).buffer(260, quad_segs=2)
    elif name == "peninsula":  # a thin peninsula (30 m wide, less than a cell) from the south shore
        land = shapely.union_all([
            shapely.box(0, 0, 3000, 150),
            shapely.Polygon([(1480, 100), (1510, 100), (1530, 1500), (1500, 1500)]),
        ])
    elif name == "ria":  # a cape with a narrow ria (an inlet) behind it
        land = shapely.Polygon([
            (0, 0), (3000, 0), (3000, 700), (2200, 700), (2150, 1100),  # the ria's east shore
            (2100, 1100), (2080, 600), (1300, 600), (1250, 1300), (1150, 1300),  # the cape
            (1100, 600), (0, 600),
        ])
    elif name == "archipelago":  # 25 small islands, 15-70 m, some a cell apart
        rng = np.random.default_rng(17)
        c = rng.uniform([600, 500], [2400, 1500], size=(25, 2))
        r = rng.uniform(15, 70, size=25)
        land = shapely.union_all(shapely.buffer(shapely.points(c), r, quad_segs=2))
    else:
        raise KeyError(name)
    return shapely.difference(sea, land)


WORLDS = ("island", "peninsula", "ria", "archipelago")


def tracks(name: str, steps: int, dt: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """Times and ``(n, 2)`` positions: robots passing along the land (always in the sea)."""
    t = np.arange(steps) * dt
    s = np.linspace(0.0, 1.0, steps)[:, None]
    if name == "island":
        ang = 2 * np.pi * s[:, 0] * 0.8
        a = np.c_[1500 + 520 * np.cos(ang), 1000 + 520 * np.sin(ang)]
        b = np.c_[np.full(steps, 500.0), 300 + 1400 * s[:, 0]]
        pos = [np.vstack([a[k], b[k]]) for k in range(steps)]
    elif name == "peninsula":
        a = np.c_[1300 - 300 * s[:, 0], 300 + 1400 * s[:, 0]]
        b = np.c_[1700 + 200 * s[:, 0], 1700 - 1400 * s[:, 0]]
        pos = [np.vstack([a[k], b[k]]) for k in range(steps)]
    elif name == "ria":
        a = np.c_[300 + 2400 * s[:, 0], np.full(steps, 1500.0)]  # along the coast, off the cape
        b = np.c_[np.full(steps, 1700.0), 800 + 300 * np.sin(4 * s[:, 0])]  # in the bay beside the cape
        pos = [np.vstack([a[k], b[k]]) for k in range(steps)]
    elif name == "archipelago":
        a = np.c_[400 + 2200 * s[:, 0], 700 + 100 * np.sin(9 * s[:, 0])]
        b = np.c_[2600 - 2200 * s[:, 0], 1300 + 100 * np.cos(7 * s[:, 0])]
        c = np.c_[1500 + 500 * np.cos(5 * s[:, 0]), 1000 + 400 * np.sin(5 * s[:, 0])]
        pos = [np.vstack([a[k], b[k], c[k]]) for k in range(steps)]
    else:
        raise KeyError(name)
    return t, pos


def back_and_forth(name: str, steps: int, dt: float, legs: int) -> list[np.ndarray]:
    """The positions of :func:`tracks` driven there and back ``legs`` times (one list of
    samples, ``dt`` apart): a long mission over the same coast, for pile-up checks."""
    _, pos = tracks(name, steps, dt)
    seq = list(pos)
    for leg in range(1, legs):
        seq += (pos[::-1] if leg % 2 else pos)[1:]
    return seq
