"""The independent checker of witness paths (paper section 5, eqs. 11 and 13).

Written from the definition with shapely, independently of the search
(:mod:`.search`): a path it accepts proves its end point possible.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry


# =====================================================================================
# The independent checker
# =====================================================================================
def check_witness(
    path,
    times,
    world_geom: BaseGeometry,
    positions_by_time: Sequence[np.ndarray],
    d: float,
    vbar: float,
    *,
    target=None,
) -> list[str]:
    """Check an intruder trajectory against the definition of a witness.

    Written from the definition only (no raster, no search code): shapely decides
    whether each segment lies in O, numpy computes distances.

    Parameters
    ----------
    path
        ``(n, 2)`` vertices ``q_0 .. q_{n-1}`` (metric frame), one per sample time.
    times
        ``(n,)`` sample times of the vertices, strictly increasing.
    world_geom
        The world O (closed set; Polygon or MultiPolygon, metric).
    positions_by_time
        ``n`` arrays ``(n_k, 2)``: the robot positions recorded at each vertex time.
    d
        Detection range (full, not shrunk): a vertex must be strictly farther than
        ``d`` from every robot at its time (eq. 11).
    vbar
        Intruder speed bound: ``|q_{k+1} - q_k| <= vbar (t_{k+1} - t_k)`` (eq. 13).
    target
        Optional ``(x, y)`` that the last vertex must equal.

    Returns
    -------
    list of str
        The problems found; empty when ``path`` is a witness.

    One function on purpose: the independent checker is written straight from the
    definition, rule after rule, so that it can be read against the paper.
    """
    problems: list[str] = []
    q = np.asarray(path, dtype=float)
    t = np.asarray(times, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) == 0:
        return [f"path must be an (n, 2) array of vertices, got shape {q.shape}"]
    if t.shape != (len(q),):
        return [f"{len(q)} vertices but {t.size} times"]
    if len(positions_by_time) != len(q):
        return [f"{len(q)} vertices but robot positions for {len(positions_by_time)} times"]
    if not np.isfinite(q).all():
        problems.append("non-finite vertex")
        return problems
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        problems.append("times are not strictly increasing")
    if target is not None:
        tx, ty = float(target[0]), float(target[1])
        if not (q[-1, 0] == tx and q[-1, 1] == ty):
            problems.append(f"ends at ({float(q[-1, 0])!r}, {float(q[-1, 1])!r}), not at the "
                            f"target ({tx!r}, {ty!r})")
    # speed
    if len(q) > 1:
        step = np.hypot(np.diff(q[:, 0]), np.diff(q[:, 1]))
        allowed = vbar * (t[1:] - t[:-1])
        bad = np.flatnonzero(~(step <= allowed))
        for k in bad[:5]:
            problems.append(
                f"segment {k}->{k + 1}: {float(step[k])!r} m in {float(t[k + 1] - t[k])!r} s "
                f"exceeds vbar*dt = {float(allowed[k])!r} m"
            )
        if len(bad) > 5:
            problems.append(f"... and {len(bad) - 5} more segments too fast")
    # inside O: every segment (a point for a zero-length segment) covered by O
    if len(q) == 1:
        geoms = shapely.points(q)
    else:
        a, b = q[:-1], q[1:]
        same = (a[:, 0] == b[:, 0]) & (a[:, 1] == b[:, 1])
        geoms = np.empty(len(a), dtype=object)
        if (~same).any():
            geoms[~same] = shapely.linestrings(np.stack([a[~same], b[~same]], axis=1))
        if same.any():
            geoms[same] = shapely.points(a[same])
    inside = shapely.covers(world_geom, geoms)
    bad = np.flatnonzero(~inside)
    for k in bad[:5]:
        what = "vertex 0" if len(q) == 1 else f"segment {k}->{k + 1}"
        problems.append(f"{what} leaves the world O")
    if len(bad) > 5:
        problems.append(f"... and {len(bad) - 5} more segments leave O")
    # outside every detection disk at every sample time
    rows = [np.asarray(p, dtype=float).reshape(-1, 2) for p in positions_by_time]
    counts = np.array([len(r) for r in rows], np.int64)
    if counts.sum():
        rob = np.concatenate(rows)
        owner = np.repeat(np.arange(len(q)), counts)
        dist = np.hypot(rob[:, 0] - q[owner, 0], rob[:, 1] - q[owner, 1])
        seen = ~(dist > d)
        if seen.any():
            ks = np.unique(owner[seen])
            for k in ks[:5]:
                sel = np.flatnonzero(owner == k)
                i = sel[int(np.argmin(dist[sel]))]
                problems.append(
                    f"vertex {k} (t={t[k]:g}) is {float(dist[i])!r} m from robot position "
                    f"{rob[i].tolist()}: within the detection range {d!r}"
                )
            if len(ks) > 5:
                problems.append(f"... and {len(ks) - 5} more vertices seen by a robot")
    return problems


