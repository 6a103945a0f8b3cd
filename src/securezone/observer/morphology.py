"""Binary mathematical morphology on finite rasters (paper section 3.2, eqs. 4-8).

Pure functions in the style of scikit-image, computed with OpenCV. A mask is a 2-D
boolean array; a footprint (structuring element) ``B`` is a 2-D array of odd shape
whose centre is the origin: entry ``(r + di, c + dj)`` of a ``(2r+1, 2c+1)``
footprint holds the offset ``(di, dj)`` (rows first, as in the masks).

Definitions (paper eqs. 4-8), with ``A`` a mask and ``B`` a footprint:

- dilation ``A + B = {a + b : a in A, b in B}`` (Minkowski sum);
- erosion ``A - B = {z : B + z ⊆ A}``;
- opening ``(A - B) + B`` and closing ``(A + B) - B``.

Border convention
-----------------
The array is a window on the infinite grid ``Z^2``. For **dilation**, everything
outside the array is *background* (no cell of ``A`` lies outside); for **erosion**,
everything outside is *foreground* (outside cells count as inside ``A``). With this
convention the finite operators keep every law of the infinite ones exactly, on the
same array and with no margin:

- duality: ``erode(A, B) == ~dilate(~A, -B)`` (``-B`` the reflected footprint), because
  complementing ``A`` also complements the outside;
- adjunction: ``A ⊆ erode(C, B)  <=>  dilate(A, B) ⊆ C``;
- hence: both increasing; ``0 in B`` implies ``erode(A) ⊆ opening(A) ⊆ A ⊆ closing(A)
  ⊆ dilate(A)``; opening and closing are idempotent.

Laws that compose footprints, ``(A + B) + C = A + (B + C)`` and
``(A - B) - C = A - (B + C)``, hold only for sets that stay at least the footprints'
radii away from the border (an intermediate result that leaves the array is lost).

The price: ``erode`` never removes a cell just because its neighbourhood leaves the
array. Callers who want "outside is background" for erosion too (e.g. a world that
stops at the array's edge) should pad with a zero border of the footprint's radius.

The Euclidean disk footprint of radius ``radius`` metres on cells of side
``spacing`` holds the offsets ``(di, dj)`` with ``spacing * hypot(di, dj) <= radius``
(cell centres inside the closed disk, see :func:`disk_kernel`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = [
    "closing",
    "closing_footprint",
    "dilate",
    "dilate_footprint",
    "disk_kernel",
    "erode",
    "erode_footprint",
    "opening",
    "opening_footprint",
]

#: Relative slack in the disk membership test ``di² + dj² <= (radius/spacing)²``, so
#: that a radius of exactly ``k * spacing`` keeps the offsets at distance ``k``
#: despite rounding in ``radius / spacing``.
_DISK_RTOL = 1e-12


def disk_kernel(radius: float, spacing: float = 1.0) -> np.ndarray:
    """The Euclidean disk footprint: offsets whose centre lies in the closed disk.

    Parameters
    ----------
    radius
        Disk radius in metres (``>= 0``).
    spacing
        Cell side ``h`` in metres (``> 0``).

    Returns
    -------
    numpy.ndarray
        ``uint8`` array of shape ``(2r+1, 2r+1)`` with ``r = floor(radius/spacing)``;
        entry ``(r + di, r + dj)`` is 1 iff ``spacing * sqrt(di² + dj²) <= radius``
        (up to a relative ``1e-12`` so that exact multiples of ``spacing`` are kept).
        Always holds the origin; symmetric, so it equals its reflection.

    Notes
    -----
    This is not ``cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2r+1, 2r+1))``: for
    ``r = 2`` the disk's rows have half-widths ``0, 1, 2, 1, 0`` (``(±1, ±2)`` lies at
    ``sqrt(5) > 2``), OpenCV's ellipse ``0, 2, 2, 2, 0``.
    """
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a finite number >= 0, got {radius!r}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    rho = radius / spacing
    r = int(math.floor(rho * (1.0 + _DISK_RTOL)))
    d = np.arange(-r, r + 1, dtype=np.int64)
    d2 = d[:, None] ** 2 + d[None, :] ** 2
    return (d2 <= rho * rho * (1.0 + 2 * _DISK_RTOL)).astype(np.uint8)


# --- helpers -----------------------------------------------------------------------
def _as_u8(mask: np.ndarray) -> np.ndarray:
    """A C-contiguous ``uint8`` 0/1 view (or copy) of a 2-D mask."""
    a = np.asarray(mask)
    if a.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {a.shape}")
    if a.dtype != np.bool_:
        a = a != 0
    return np.ascontiguousarray(a).view(np.uint8)


def _check_footprint(footprint: np.ndarray) -> np.ndarray:
    fp = np.asarray(footprint)
    if fp.ndim != 2 or fp.shape[0] % 2 == 0 or fp.shape[1] % 2 == 0:
        raise ValueError(f"footprint must be 2-D with odd sides, got shape {fp.shape}")
    return np.ascontiguousarray(fp != 0, dtype=np.uint8)


def _finish(res: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """Return ``res`` as a bool array, written into ``out`` when given."""
    if out is None:
        return res.view(np.bool_)
    if out.shape != res.shape:
        raise ValueError(f"out has shape {out.shape}, expected {res.shape}")
    np.copyto(out, res.view(np.bool_), casting="unsafe")
    return out


def _morph(
    op: str, mask: np.ndarray, footprint: np.ndarray, out: np.ndarray | None
) -> np.ndarray:
    src = _as_u8(mask)
    fp = _check_footprint(footprint)
    if not fp.any():
        # Empty structuring element: A + {} = {} and A - {} = everything.
        res = np.full(src.shape, op == "erode", dtype=np.uint8)
        return _finish(res, out)
    if op == "dilate":
        # cv2.dilate computes dst(p) = max_{o in K} src(p + o); the Minkowski sum
        # needs src(p - b), so K is the reflection of B. Outside = 0 (background).
        res = cv2.dilate(
            src, fp[::-1, ::-1].copy(), borderType=cv2.BORDER_CONSTANT, borderValue=0
        )
    else:
        # cv2.erode computes dst(p) = min_{o in K} src(p + o), i.e. {z : B + z ⊆ A}
        # with K = B. Outside = 1 (foreground).
        res = cv2.erode(src, fp, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return _finish(res, out)


# --- any footprint ------------------------------------------------------------------
def dilate_footprint(
    mask: np.ndarray, footprint: np.ndarray, *, out: np.ndarray | None = None
) -> np.ndarray:
    """Dilation ``A + B`` (paper eq. 4) by an odd-shaped footprint centred on the origin.

    Parameters
    ----------
    mask
        2-D mask ``A`` (nonzero = in ``A``).
    footprint
        2-D array with odd sides; its centre is the offset ``(0, 0)``.
    out
        Optional array of ``mask``'s shape to write the result into (may be ``mask``).

    Returns
    -------
    numpy.ndarray
        Boolean mask of ``A + B``; outside the array counts as background.
    """
    return _morph("dilate", mask, footprint, out)


def erode_footprint(
    mask: np.ndarray, footprint: np.ndarray, *, out: np.ndarray | None = None
) -> np.ndarray:
    """Erosion ``{z : B + z ⊆ A}`` (paper eq. 6); outside the array counts as foreground.

    See :func:`dilate_footprint` for the parameters; the border convention makes
    ``erode_footprint(A, B) == ~dilate_footprint(~A, B[::-1, ::-1])`` exactly.
    """
    return _morph("erode", mask, footprint, out)


def opening_footprint(
    mask: np.ndarray, footprint: np.ndarray, *, out: np.ndarray | None = None
) -> np.ndarray:
    """Opening ``(A - B) + B`` (paper eq. 7): a subset of ``A``; idempotent."""
    return dilate_footprint(erode_footprint(mask, footprint), footprint, out=out)


def closing_footprint(
    mask: np.ndarray, footprint: np.ndarray, *, out: np.ndarray | None = None
) -> np.ndarray:
    """Closing ``(A + B) - B`` (paper eq. 8): a superset of ``A``; idempotent."""
    return erode_footprint(dilate_footprint(mask, footprint), footprint, out=out)


# --- Euclidean disk -----------------------------------------------------------------
def dilate(
    mask: np.ndarray, radius: float, *, spacing: float = 1.0, out: np.ndarray | None = None
) -> np.ndarray:
    """Dilation of ``mask`` by the Euclidean disk of radius ``radius`` metres.

    Parameters
    ----------
    mask
        2-D mask (nonzero = foreground).
    radius
        Disk radius in metres (``>= 0``; ``0`` gives a copy).
    spacing
        Cell side in metres.
    out
        Optional output array of the same shape (may be ``mask`` itself).

    Returns
    -------
    numpy.ndarray
        Boolean mask of ``A + B`` with ``B = disk_kernel(radius, spacing)``; cells
        outside the array count as background.

    Notes
    -----
    This is a dilation of cell *centres* by a disk (the discrete ``A + B`` of eq. 4),
    not a guaranteed over-approximation of the dilation of cell squares: a point of a
    cell may reach points of cells that this dilation leaves out.
    """
    return dilate_footprint(mask, disk_kernel(radius, spacing), out=out)


def erode(
    mask: np.ndarray, radius: float, *, spacing: float = 1.0, out: np.ndarray | None = None
) -> np.ndarray:
    """Erosion by the Euclidean disk of radius ``radius``; outside counts as foreground.

    Same parameters as :func:`dilate`. The disk is symmetric, so
    ``erode(A, r) == ~dilate(~A, r)`` exactly (see the module's border convention).
    """
    return erode_footprint(mask, disk_kernel(radius, spacing), out=out)


def opening(
    mask: np.ndarray, radius: float, *, spacing: float = 1.0, out: np.ndarray | None = None
) -> np.ndarray:
    """Opening ``(A - B) + B`` by the Euclidean disk (paper eq. 7); ``⊆ A``."""
    return opening_footprint(mask, disk_kernel(radius, spacing), out=out)


def closing(
    mask: np.ndarray, radius: float, *, spacing: float = 1.0, out: np.ndarray | None = None
) -> np.ndarray:
    """Closing ``(A + B) - B`` by the Euclidean disk (paper eq. 8); ``⊇ A``."""
    return closing_footprint(mask, disk_kernel(radius, spacing), out=out)
