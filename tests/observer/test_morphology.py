"""Laws of binary morphology (paper section 3.2) as property tests, and a brute-force check.

The border convention of :mod:`securezone.observer.morphology` (outside = background
for dilation, foreground for erosion) makes every law below hold exactly on the
finite array, so the tests compare masks bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from securezone.observer import morphology as m

SETTINGS = settings(max_examples=150, deadline=None)


# --- strategies ------------------------------------------------------------------------
def masks(max_side: int = 20, min_side: int = 1):
    shape = st.tuples(
        st.integers(min_side, max_side), st.integers(min_side, max_side)
    )
    return shape.flatmap(lambda s: arrays(np.bool_, s))


@st.composite
def footprints(draw, with_origin: bool | None = True, max_half: int = 3):
    """Odd-shaped footprints; ``with_origin`` True forces 0 in B, None leaves it free."""
    hr = draw(st.integers(0, max_half))
    hc = draw(st.integers(0, max_half))
    fp = draw(arrays(np.bool_, (2 * hr + 1, 2 * hc + 1)))
    if with_origin:
        fp[hr, hc] = True
    return fp.astype(np.uint8)


@st.composite
def mask_and_footprint(draw, with_origin: bool | None = True, max_side: int = 20):
    return draw(masks(max_side)), draw(footprints(with_origin))


@st.composite
def nested_masks(draw, max_side: int = 20):
    """``(A, C)`` with ``A ⊆ C``."""
    c = draw(masks(max_side))
    keep = draw(arrays(np.bool_, c.shape))
    return c & keep, c


radii = st.floats(0.0, 4.0, allow_nan=False)
spacings = st.sampled_from([0.3, 0.5, 1.0, 1.7, 2.0])


def subset(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(~a | b))


# --- brute-force reference -----------------------------------------------------------
def offsets(fp: np.ndarray) -> list[tuple[int, int]]:
    hr, hc = fp.shape[0] // 2, fp.shape[1] // 2
    return [(int(i) - hr, int(j) - hc) for i, j in zip(*np.nonzero(fp), strict=True)]


def brute_dilate(a: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``{p : exists b in B, p - b in A}``; outside the array is not in A."""
    ny, nx = a.shape
    out = np.zeros_like(a, dtype=bool)
    for i in range(ny):
        for j in range(nx):
            for di, dj in offsets(fp):
                si, sj = i - di, j - dj
                if 0 <= si < ny and 0 <= sj < nx and a[si, sj]:
                    out[i, j] = True
                    break
    return out


def brute_erode(a: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``{z : for all b in B, z + b in A}``; outside the array counts as in A."""
    ny, nx = a.shape
    out = np.ones_like(a, dtype=bool)
    for i in range(ny):
        for j in range(nx):
            for di, dj in offsets(fp):
                si, sj = i + di, j + dj
                if 0 <= si < ny and 0 <= sj < nx and not a[si, sj]:
                    out[i, j] = False
                    break
    return out


def brute_disk(radius: float, spacing: float) -> set[tuple[int, int]]:
    r = int(radius / spacing) + 2
    return {
        (di, dj)
        for di in range(-r, r + 1)
        for dj in range(-r, r + 1)
        if spacing * math.hypot(di, dj) <= radius * (1 + 1e-12)
    }


@SETTINGS
@given(mask_and_footprint(with_origin=None, max_side=12))
def test_footprint_ops_match_brute_force(af):
    a, fp = af
    assert np.array_equal(m.dilate_footprint(a, fp), brute_dilate(a, fp))
    assert np.array_equal(m.erode_footprint(a, fp), brute_erode(a, fp))


@SETTINGS
@given(masks(12), radii, spacings)
def test_disk_ops_match_brute_force(a, radius, spacing):
    fp = m.disk_kernel(radius, spacing)
    assert set(offsets(fp)) == brute_disk(radius, spacing)
    assert np.array_equal(m.dilate(a, radius, spacing=spacing), brute_dilate(a, fp))
    assert np.array_equal(m.erode(a, radius, spacing=spacing), brute_erode(a, fp))


def test_brute_force_conventions_by_hand():
    a = np.zeros((5, 5), bool)
    a[2, 2] = True
    shift = np.zeros((3, 3), np.uint8)
    shift[1, 2] = 1  # B = {(0, +1)}: A + B moves A one column to the right
    expected = np.zeros_like(a)
    expected[2, 3] = True
    assert np.array_equal(m.dilate_footprint(a, shift), expected)
    # erosion by B = {(0, +1)}: z with z + (0, 1) in A, i.e. A moved left
    expected = np.zeros_like(a)
    expected[2, 1] = True
    expected[:, 4] = True  # z + (0, 1) is outside the array: counts as foreground
    assert np.array_equal(m.erode_footprint(a, shift), expected)


# --- the disk kernel --------------------------------------------------------------------
def test_disk_kernel_values():
    assert m.disk_kernel(0.0).tolist() == [[1]]
    assert m.disk_kernel(0.99).tolist() == [[1]]
    assert m.disk_kernel(1.0).tolist() == [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    assert m.disk_kernel(math.sqrt(2)).tolist() == [[1, 1, 1]] * 3
    k2 = m.disk_kernel(2.0)
    assert k2.sum(axis=1).tolist() == [1, 3, 5, 3, 1]  # not MORPH_ELLIPSE (1, 5, 5, 5, 1)
    # an exact multiple of the spacing keeps the offsets at that distance
    assert m.disk_kernel(3.0, spacing=0.3).shape == (21, 21)
    assert m.disk_kernel(0.3 * 7, spacing=0.3)[7, 0] == 1


@SETTINGS
@given(radii, spacings)
def test_disk_kernel_symmetric_with_origin(radius, spacing):
    k = m.disk_kernel(radius, spacing)
    r = k.shape[0] // 2
    assert k.shape[0] == k.shape[1] and k[r, r] == 1
    assert np.array_equal(k, k[::-1, ::-1]) and np.array_equal(k, k.T)
    assert k[r].all() if r else True  # the row through the origin is full


@pytest.mark.parametrize("bad", [(-1.0, 1.0), (float("nan"), 1.0), (1.0, 0.0), (1.0, -2.0)])
def test_disk_kernel_rejects_bad_input(bad):
    with pytest.raises(ValueError):
        m.disk_kernel(*bad)


# --- laws ---------------------------------------------------------------------------
@SETTINGS
@given(mask_and_footprint(with_origin=True))
def test_dilation_extensive_erosion_antiextensive(af):
    a, fp = af
    assert subset(a, m.dilate_footprint(a, fp))
    assert subset(m.erode_footprint(a, fp), a)


@SETTINGS
@given(nested_masks(), footprints(with_origin=None))
def test_increasing(ac, fp):
    a, c = ac
    assert subset(m.dilate_footprint(a, fp), m.dilate_footprint(c, fp))
    assert subset(m.erode_footprint(a, fp), m.erode_footprint(c, fp))


@SETTINGS
@given(mask_and_footprint(with_origin=None))
def test_duality(af):
    a, fp = af
    reflected = fp[::-1, ::-1]
    assert np.array_equal(m.erode_footprint(a, fp), ~m.dilate_footprint(~a, reflected))
    assert np.array_equal(m.dilate_footprint(a, fp), ~m.erode_footprint(~a, reflected))


@SETTINGS
@given(masks(), radii, spacings)
def test_duality_disk(a, radius, spacing):
    assert np.array_equal(
        m.erode(a, radius, spacing=spacing), ~m.dilate(~a, radius, spacing=spacing)
    )


@SETTINGS
@given(mask_and_footprint(with_origin=True))
def test_opening_closing_sandwich(af):
    """``0 in B => A - B ⊆ A∘B ⊆ A ⊆ A•B ⊆ A + B`` (paper section 3.2)."""
    a, fp = af
    er, op = m.erode_footprint(a, fp), m.opening_footprint(a, fp)
    cl, di = m.closing_footprint(a, fp), m.dilate_footprint(a, fp)
    assert subset(er, op) and subset(op, a) and subset(a, cl) and subset(cl, di)


@SETTINGS
@given(mask_and_footprint(with_origin=None))
def test_opening_closing_bounds_any_footprint(af):
    """``A∘B ⊆ A ⊆ A•B`` holds even when B does not hold the origin."""
    a, fp = af
    assert subset(m.opening_footprint(a, fp), a)
    assert subset(a, m.closing_footprint(a, fp))


@SETTINGS
@given(masks(), footprints(with_origin=None), st.data())
def test_adjunction(a, fp, data):
    """``A ⊆ (C - B)  <=>  (A + B) ⊆ C``, on random pairs and on pairs where one side holds."""
    c = data.draw(arrays(np.bool_, a.shape))
    assert subset(a, m.erode_footprint(c, fp)) == subset(m.dilate_footprint(a, fp), c)
    # A below the erosion of C: the right-hand side must hold
    a1 = a & m.erode_footprint(c, fp)
    assert subset(m.dilate_footprint(a1, fp), c)
    # C above the dilation of A: the left-hand side must hold
    c1 = c | m.dilate_footprint(a, fp)
    assert subset(a, m.erode_footprint(c1, fp))
    # and a counterexample to one side is one to the other
    if not subset(m.dilate_footprint(a, fp), c):
        assert not subset(a, m.erode_footprint(c, fp))


@SETTINGS
@given(mask_and_footprint(with_origin=None))
def test_opening_closing_idempotent(af):
    a, fp = af
    op = m.opening_footprint(a, fp)
    cl = m.closing_footprint(a, fp)
    assert np.array_equal(m.opening_footprint(op, fp), op)
    assert np.array_equal(m.closing_footprint(cl, fp), cl)


@SETTINGS
@given(masks(), radii, spacings)
def test_disk_laws(a, radius, spacing):
    kw = {"spacing": spacing}
    op, cl = m.opening(a, radius, **kw), m.closing(a, radius, **kw)
    assert subset(m.erode(a, radius, **kw), op) and subset(op, a)
    assert subset(a, cl) and subset(cl, m.dilate(a, radius, **kw))
    assert np.array_equal(m.opening(op, radius, **kw), op)
    assert np.array_equal(m.closing(cl, radius, **kw), cl)


@SETTINGS
@given(masks(12), footprints(with_origin=None, max_half=2), footprints(None, max_half=2))
def test_dilation_associative_away_from_border(a, b, c):
    """``(A + B) + C = A + (B + C)`` once A stays a footprint radius from the border."""
    pad = 4
    a = np.pad(a, pad)
    bc = m.dilate_footprint(_pad_to(b, c), c).astype(np.uint8)  # the footprint B + C
    assert np.array_equal(
        m.dilate_footprint(m.dilate_footprint(a, b), c), m.dilate_footprint(a, bc)
    )


def _pad_to(b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``b`` padded so that ``b + c`` fits in it (odd shape, same centre)."""
    return np.pad(b, ((c.shape[0] // 2,) * 2, (c.shape[1] // 2,) * 2))


# --- interface ------------------------------------------------------------------------
def test_out_and_dtypes():
    rng = np.random.default_rng(0)
    a = rng.random((30, 40)) < 0.3
    ref = m.dilate(a, 2.5)
    assert ref.dtype == np.bool_ and ref.shape == a.shape
    assert np.array_equal(m.dilate(a.astype(np.uint8) * 7, 2.5), ref)  # nonzero = foreground
    assert np.array_equal(m.dilate(np.asfortranarray(a), 2.5), ref)
    out = np.empty_like(a)
    assert m.dilate(a, 2.5, out=out) is out and np.array_equal(out, ref)
    b = a.copy()
    m.dilate(b, 2.5, out=b)  # in place
    assert np.array_equal(b, ref)
    out8 = np.empty(a.shape, np.uint8)
    m.erode(a, 1.0, out=out8)
    assert np.array_equal(out8.astype(bool), m.erode(a, 1.0))
    with pytest.raises(ValueError):
        m.dilate(a, 1.0, out=np.empty((3, 3), bool))
    with pytest.raises(ValueError):
        m.dilate(np.zeros((2, 2, 2), bool), 1.0)
    with pytest.raises(ValueError):
        m.dilate_footprint(a, np.ones((2, 3), np.uint8))


def test_empty_footprint():
    a = np.eye(4, dtype=bool)
    empty = np.zeros((3, 3), np.uint8)
    assert not m.dilate_footprint(a, empty).any()
    assert m.erode_footprint(a, empty).all()


def test_opening_removes_speck_closing_fills_hole():
    a = np.zeros((20, 20), bool)
    a[2:12, 2:12] = True
    a[16, 16] = True  # a speck
    a[6, 6] = False  # a pin hole
    op = m.opening(a, 1.0)
    cl = m.closing(a, 1.0)
    assert not op[16, 16] and op[3, 3]
    assert cl[6, 6] and cl[16, 16]


def test_dilating_a_point_draws_the_disk():
    a = np.zeros((21, 21), bool)
    a[10, 10] = True
    k = m.disk_kernel(6.3, 0.9)  # r = 7 cells
    r = k.shape[0] // 2
    d = m.dilate(a, 6.3, spacing=0.9)
    assert np.array_equal(d[10 - r : 10 + r + 1, 10 - r : 10 + r + 1], k.astype(bool))
    assert d.sum() == k.sum()
