"""Classifying points of a run: witnessed, secure, or in the uncertainty band.

A point with a witness (:mod:`.search`) is possible for the continuous problem; one the
raster calls possible without a witness lies in the band between the guaranteed answer
and the truth; tightness is the fraction of the band that witnesses explain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..world.grid import WorldRaster
from .problem import EscapeProblem
from .search import Witness, find_witnesses


@dataclass
class Classified:
    """Targets sorted into witness / uncertainty band / secure at one sample."""

    k: int
    targets: np.ndarray
    status: np.ndarray  # str: "witness", "band", "secure", "outside"
    witnesses: list[Witness | None]
    in_band_zone: np.ndarray  # bool: within ``band_cells`` of the secure zone
    witness_in_secure: np.ndarray  # bool: a witness into a reported secure cell (unsound!)

    def counts(self) -> dict[str, int]:
        return {s: int(np.sum(self.status == s)) for s in ("witness", "band", "secure", "outside")}


def secure_mask(raster: WorldRaster, possible: np.ndarray) -> np.ndarray:
    """Guaranteed secure cells (eq. 3): cells of O (outer raster) not in the possible set."""
    return raster.outer & ~possible


def near_secure(secure: np.ndarray, band_cells: int) -> np.ndarray:
    """Cells within ``band_cells`` (Chebyshev) of a secure cell."""
    if band_cells <= 0 or not secure.any():
        return secure.copy()
    from scipy import ndimage

    return ndimage.binary_dilation(secure, structure=np.ones((2 * band_cells + 1,) * 2, bool))


def classify_targets(problem: EscapeProblem, k: int, targets: np.ndarray, possible: np.ndarray,
                     witnesses: list[Witness | None], *, band_cells: int = 2) -> Classified:
    """Sort targets at sample ``k`` by what is known about them.

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    k
        Sample index.
    targets
        ``(n, 2)`` points (metric).
    possible
        The raster possible set at ``k`` (bool grid).
    witnesses
        One :class:`Witness` or None per target.
    band_cells
        Width of the band along the secure zone flagged in ``in_band_zone``.

    Returns
    -------
    Classified
        ``"witness"`` (a witness exists); without one ``"secure"`` (its cell is reported
        secure) or ``"band"`` (the uncertainty band); ``"outside"`` if not in O.
    """
    g = problem.grid
    targets = np.asarray(targets, float).reshape(-1, 2)
    ci, cj = g.cell_of(targets[:, 0], targets[:, 1])
    ok = (ci >= 0) & (ci < g.ny) & (cj >= 0) & (cj < g.nx)
    inO = ok & shapely.contains_xy(problem.geometry, targets[:, 0], targets[:, 1])
    sec = secure_mask(problem.raster, possible)
    cis, cjs = np.clip(ci, 0, g.ny - 1), np.clip(cj, 0, g.nx - 1)
    in_sec = ok & sec[cis, cjs]
    near = ok & near_secure(sec, band_cells)[cis, cjs]
    status = np.full(len(targets), "band", dtype=object)
    status[in_sec] = "secure"
    has = np.array([w is not None for w in witnesses], bool)
    status[has] = "witness"
    status[~inO] = "outside"
    return Classified(k=k, targets=targets, status=status.astype(str), witnesses=witnesses,
                      in_band_zone=near, witness_in_secure=has & in_sec)


def sample_targets(raster: WorldRaster, mask: np.ndarray, n: int, rng: np.random.Generator,
                   geometry: BaseGeometry | None = None) -> np.ndarray:
    """``n`` points uniform (by area) in ``O ∩ union(cells of mask)``.

    Cells are drawn with weights equal to their area in O, points uniformly in the
    cell, and points outside O (when ``geometry`` is given) are redrawn.
    """
    g = raster.grid
    w = np.where(mask, raster.fraction, 0).ravel().astype(np.float64)
    if n <= 0 or w.sum() <= 0:
        return np.zeros((0, 2))
    w /= w.sum()
    out = np.zeros((0, 2))
    for _ in range(50):
        need = n - len(out)
        if need <= 0:
            break
        m = max(2 * need, 16)
        c = rng.choice(len(w), size=m, p=w)
        i, j = np.divmod(c, g.nx)
        x = g.x0 + (j + rng.random(m)) * g.h
        y = g.y0 + (i + rng.random(m)) * g.h
        if geometry is not None:
            keep = shapely.contains_xy(geometry, x, y)
            x, y = x[keep], y[keep]
        out = np.vstack([out, np.column_stack([x, y])[:need]])
    return out[:n]


def witness_fraction(problem: EscapeProblem, possible: np.ndarray, k: int, n: int,
                     rng: np.random.Generator, *, band_cells: int = 2,
                     complete: bool = False) -> dict:
    """Tightness: the fraction of sampled points of X (by area) that have a witness.

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    possible
        Raster possible set at ``k`` (the forward one, or forward ∩ backward).
    k
        Sample index.
    n
        Number of points sampled in the possible set.
    rng
        Random generator.
    band_cells
        Width (cells) of the band along the secure zone's boundary that is reported
        apart.
    complete
        Require complete witnesses (smoothed runs).

    Returns
    -------
    dict
        ``all`` (fraction over all sampled points), ``outside_band`` (over the points
        farther than ``band_cells`` cells from the secure zone), the counts, and the
        classified targets under ``"classified"``.
    """
    targets = sample_targets(problem.raster, possible, n, rng, problem.geometry)
    ans = find_witnesses(problem, {k: targets}, complete=complete)
    cl = classify_targets(problem, k, targets, possible, ans[k], band_cells=band_cells)
    has = cl.status == "witness"
    far = ~cl.in_band_zone
    return {
        "k": int(k),
        "time": float(problem.times[k]),
        "samples": int(len(targets)),
        "all": float(has.mean()) if len(has) else 1.0,
        "outside_band": float(has[far].mean()) if far.any() else 1.0,
        "samples_outside_band": int(far.sum()),
        "band_cells": int(band_cells),
        "witness": int(has.sum()),
        "witness_outside_band": int((has & far).sum()),
        "witness_in_secure": int(np.sum(cl.witness_in_secure)),
        "check_failures": int(ans.check_failures),
        "classified": cl,
    }


