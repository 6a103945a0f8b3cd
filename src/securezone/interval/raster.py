"""Guaranteed rasterization from separators: cells proved inside or outside a footprint."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from .footprints import Disk, Footprint, SeparatorFootprint, _BoundSeparator
from .rounding import (
    _as_poses,
    _box_bounds,
    _check_range,
    _in_codac_mode,
    require_codac,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..world.grid import Grid



# --- guaranteed rasterization from separators -----------------------------------------
@_in_codac_mode
def footprint_cells(
    sep: Any, grid: Grid, bbox: Sequence[float] | None = None
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """Cells of ``grid`` certainly inside, and possibly touching, the set of ``sep``.

    Cell ``(i, j)`` is the closed square of :mod:`securezone.world.grid`. The grid window
    (the cells meeting ``bbox``, or the whole grid) is split recursively along cell
    lines; a block is decided when the separator proves it wholly inside (all its
    cells inside) or wholly outside (none touch), otherwise it is shrunk to the
    cells that meet both parts of the separation and split again, down to single
    cells. A single undecided cell may touch but is not inside. Boxes are widened by
    ``1e-9 h`` so rounding in cell coordinates only makes ``inside`` smaller and
    ``touch`` larger.

    Parameters
    ----------
    sep
        A codac separator (``separate(x) -> BoxPair``).
    grid
        The observer's grid.
    bbox
        ``(xmin, ymin, xmax, ymax)`` holding the set; cells outside it are not tested.

    Returns
    -------
    i0, j0, inside, touch
        ``inside[r, s]`` and ``touch[r, s]`` describe cell ``(i0 + r, j0 + s)``;
        the window is trimmed to the cells that may touch (empty arrays if none).
        ``inside`` implies ``touch``.
    """
    c = require_codac()
    h, gx0, gy0 = grid.h, grid.x0, grid.y0
    if bbox is None:
        ia, ib, ja, jb = 0, grid.ny, 0, grid.nx
    else:
        bx0, by0, bx1, by1 = (float(v) for v in bbox)
        if not (bx1 >= bx0 and by1 >= by0):
            raise InputError(f"footprint bounding box {tuple(bbox)!r} is not a box")
        ja = max(0, math.floor((bx0 - gx0) / h) - 1)
        jb = min(grid.nx, math.floor((bx1 - gx0) / h) + 2)
        ia = max(0, math.floor((by0 - gy0) / h) - 1)
        ib = min(grid.ny, math.floor((by1 - gy0) / h) + 2)
    if ia >= ib or ja >= jb:
        return 0, 0, np.zeros((0, 0), bool), np.zeros((0, 0), bool)
    inside = np.zeros((ib - ia, jb - ja), dtype=bool)
    touch = np.zeros_like(inside)
    pad = 1e-9 * h
    dlt = 1e-6  # in cells: index rounding slack (safe side)

    def rect_box(r0: int, r1: int, s0: int, s1: int) -> Any:
        xl = gx0 + (ja + s0) * h - pad
        xu = gx0 + (ja + s1) * h + pad
        yl = gy0 + (ia + r0) * h - pad
        yu = gy0 + (ia + r1) * h + pad
        return c.IntervalVector([[xl, xu], [yl, yu]])

    def cells_meeting(b: Any, r0: int, r1: int, s0: int, s1: int) -> tuple[int, int, int, int]:
        """Window-relative cell ranges (half-open) meeting box ``b``, clipped to the rect."""
        xl, yl, xu, yu = _box_bounds(b)
        q0 = math.ceil((xl - gx0) / h - 1 - dlt) - ja
        q1 = math.floor((xu - gx0) / h + dlt) - ja + 1
        p0 = math.ceil((yl - gy0) / h - 1 - dlt) - ia
        p1 = math.floor((yu - gy0) / h + dlt) - ia + 1
        return max(r0, p0), min(r1, p1), max(s0, q0), min(s1, q1)

    stack = [(0, ib - ia, 0, jb - ja)]
    while stack:
        r0, r1, s0, s1 = stack.pop()
        if r0 >= r1 or s0 >= s1:
            continue
        bp = sep.separate(rect_box(r0, r1, s0, s1))
        if bp.outer.is_empty():
            continue
        if bp.inner.is_empty():
            inside[r0:r1, s0:s1] = True
            touch[r0:r1, s0:s1] = True
            continue
        if r1 - r0 == 1 and s1 - s0 == 1:
            touch[r0, s0] = True
            continue
        o = cells_meeting(bp.outer, r0, r1, s0, s1)  # cells that may touch
        if o[0] >= o[1] or o[2] >= o[3]:
            continue
        n = cells_meeting(bp.inner, *o)  # of those, cells that may be partly outside
        inside[o[0] : o[1], o[2] : o[3]] = True  # cells of `o` missing bp.inner are inside
        touch[o[0] : o[1], o[2] : o[3]] = True
        if n[0] >= n[1] or n[2] >= n[3]:
            continue
        inside[n[0] : n[1], n[2] : n[3]] = False
        touch[n[0] : n[1], n[2] : n[3]] = False
        if n == (r0, r1, s0, s1):  # no progress: split the longer side
            if r1 - r0 >= s1 - s0:
                m = (r0 + r1) // 2
                stack += [(r0, m, s0, s1), (m, r1, s0, s1)]
            else:
                m = (s0 + s1) // 2
                stack += [(r0, r1, s0, m), (r0, r1, m, s1)]
        else:
            stack.append(n)
    rows = np.flatnonzero(touch.any(axis=1))
    cols = np.flatnonzero(touch.any(axis=0))
    if not len(rows):
        return ia, ja, np.zeros((0, 0), bool), np.zeros((0, 0), bool)
    a0, a1, b0, b1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    return (int(ia + a0), int(ja + b0), inside[a0:a1, b0:b1].copy(), touch[a0:a1, b0:b1].copy())


def fleet_footprints(
    robots: Any, d: float, footprint: Footprint | None = None
) -> list[SeparatorFootprint]:
    """One :class:`SeparatorFootprint` per robot (``(n, 2)`` positions or ``(n, 3)`` poses)."""
    fp = Disk() if footprint is None else footprint
    d = _check_range(d)
    return [
        SeparatorFootprint(_BoundSeparator(fp, tuple(p.tolist()), d), fp.bounds(p, d))
        for p in _as_poses(robots)
    ]
