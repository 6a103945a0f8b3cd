"""A spatial index of points over square buckets (CSR), shared by the observer and the proof.

Robots are sorted into buckets of side at least twice the detection radius, so that the
cells (or intruder positions) near a point only look at the 3 x 3 buckets around it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bucket_points"]


def bucket_points(px: np.ndarray, py: np.ndarray, x0: float, y0: float, side: float,
                  nbx: int, nby: int, group: np.ndarray | None = None,
                  ngroups: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Sort points into the buckets of side ``side`` starting at ``(x0, y0)``.

    Parameters
    ----------
    px, py
        Point coordinates.
    x0, y0, side, nbx, nby
        The bucket grid; indices outside it are clamped to its border buckets.
    group, ngroups
        Optional group of each point (e.g. its sample index), points sorted by group
        first: one index per group, in one call.

    Returns
    -------
    order : (n,) int64
        Point indices, bucket by bucket (stable: in input order within a bucket).
    start : (ngroups * nbx * nby + 1,) int64
        Points of bucket ``b`` of group ``g`` are ``order[start[g*nb + b]:start[g*nb + b + 1]]``.
    """
    bx = np.clip(np.floor((np.asarray(px, float) - x0) / side), 0, nbx - 1).astype(np.int64)
    by = np.clip(np.floor((np.asarray(py, float) - y0) / side), 0, nby - 1).astype(np.int64)
    key = by * nbx + bx
    if group is not None:
        key = np.asarray(group, np.int64) * (nbx * nby) + key
    order = np.argsort(key, kind="stable").astype(np.int64)
    counts = np.bincount(key, minlength=ngroups * nbx * nby)
    start = np.zeros(len(counts) + 1, np.int64)
    np.cumsum(counts, out=start[1:])
    return order, start
