"""Pictures drawn smaller than their cells never show more secure sea than the raster."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from securezone.viz.maps import (  # noqa: E402
    SECURE,
    X_BLUE,
    ClassLayer,
    classify,
    classify_blocks,
    draw_classes,
    least_secure_blocks,
)

# least secure first: X 1, band 2, anticausal only 4, land 0, ocean 5, secure 3
ORDER = [1, 2, 4, 0, 5, 3]


def _brute(classes: np.ndarray, f: int) -> np.ndarray:
    ny, nx = classes.shape
    out = np.empty((-(-ny // f), -(-nx // f)), np.uint8)
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            block = set(classes[i * f:(i + 1) * f, j * f:(j + 1) * f].ravel().tolist())
            out[i, j] = next(c for c in ORDER if c in block)
    return out


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 23), st.integers(1, 23)), elements=st.integers(0, 5)),
       st.integers(1, 9))
def test_blocks_show_their_least_secure_class(classes, f):
    got = least_secure_blocks(classes, f)
    np.testing.assert_array_equal(got, _brute(classes, f))


class _World:  # what classify reads of a world raster
    def __init__(self, outer):
        self.outer = outer


def _classes_by_masks(world, inner, outer=None, anticausal=None, ocean=None):
    """The class rule written with whole-grid masks (the oracle of the kernel)."""
    c = np.zeros(world.outer.shape, np.uint8)
    if ocean is not None:
        c[ocean] = 5
    c[world.outer] = 1
    if outer is not None:
        c[world.outer & outer & ~inner] = 2
    if anticausal is not None:
        c[world.outer & anticausal & ~inner] = 4
    c[world.outer & inner] = 3
    return c


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.integers(1, 30), st.integers(1, 9),
       st.tuples(st.booleans(), st.booleans(), st.booleans()))
def test_classes_reduced_in_one_pass_are_the_blocks_of_the_class_raster(seed, ny, nx, f, given_):
    """The class raster, and the animation's one-pass reduction of it (``classify_blocks``),
    against the class rule on whole-grid masks and its blocks by brute force, with or
    without the band, the anticausal set and the ocean."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.05, 0.95, 5)
    world = _World(rng.random((ny, nx)) < p[0])
    inner = rng.random((ny, nx)) < p[1]
    extra = [rng.random((ny, nx)) < q if g else None for q, g in zip(p[2:], given_, strict=True)]
    classes = _classes_by_masks(world, inner, *extra)
    np.testing.assert_array_equal(classify(world, inner, *extra), classes)
    np.testing.assert_array_equal(classify_blocks(world, inner, *extra, factor=f), _brute(classes, f))


def test_classes_reduced_in_one_pass_refuse_a_mask_of_another_shape():
    world = _World(np.ones((4, 5), bool))
    with pytest.raises(ValueError, match="shape"):
        classify_blocks(world, np.ones((5, 4), bool), factor=2)


def _rgb(hexcolour: str) -> np.ndarray:
    return np.array(mcolors.to_rgb(hexcolour))


def _count(img: np.ndarray, colour: str) -> int:
    return int((np.abs(img[:, :, :3] - _rgb(colour)).max(axis=2) < 0.02).sum())


@given(st.integers(0, 2**32 - 1), st.sampled_from([(3000, 2000, 7.5), (2058, 2354, 5.0), (700, 500, 4.0)]))
@settings(max_examples=6, deadline=None)
def test_lone_cells_of_x_in_a_fine_secure_sea_stay_visible(seed, case):
    # a picture with a few pixels a cell side or a few cells a pixel: each lone cell of X
    # shows blue at its place (nearest-neighbour resampling, or a stride, misses most)
    nx, ny, inches = case
    dpi = 88
    rng = np.random.default_rng(seed)
    classes = np.full((ny, nx), 3, np.uint8)
    ys, xs = rng.integers(0, ny, 12), rng.integers(0, nx, 12)
    classes[: ny // 3, : nx // 5] = 0  # some land: it may hide secure sea, never X
    classes[ys, xs] = 1
    fig = plt.figure(figsize=(inches, inches * ny / nx), dpi=dpi)
    try:
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_axis_off()
        layer = draw_classes(ax, None, classes, extent=(0, nx, 0, ny))
        ax.set_xlim(0, nx)
        ax.set_ylim(0, ny)
        layer.fit(dpi)
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[::-1, :, :3] / 255.0  # row 0 at the bottom
    finally:
        plt.close(fig)
    H, W = img.shape[:2]
    blue = (np.abs(img - _rgb(X_BLUE)).max(axis=2) < 0.02)
    for y, x in zip(ys, xs, strict=True):
        # the pixels that the cell's square covers, one pixel of slack for rounding
        c0, c1 = int(np.floor(x * W / nx)) - 1, int(np.ceil((x + 1) * W / nx)) + 1
        r0, r1 = int(np.floor(y * H / ny)) - 1, int(np.ceil((y + 1) * H / ny)) + 1
        assert blue[max(r0, 0):r1, max(c0, 0):c1].any(), (x, y)
    assert _count(img, SECURE) > 0


def test_fit_makes_a_block_at_least_a_pixel():
    fig, ax = plt.subplots(figsize=(4, 3), dpi=50)
    try:
        classes = np.full((900, 1200), 3, np.uint8)
        layer = draw_classes(ax, None, classes, extent=(0, 1200, 0, 900))
        ax.set_xlim(0, 1200)
        ax.set_ylim(0, 900)
        ax.set_aspect("equal")
        fig.tight_layout()
        for dpi in (50, 100, 300):
            f = layer.fit(dpi)
            box = ax.get_window_extent()
            px_per_cell = box.width * dpi / fig.dpi / 1200
            assert f * px_per_cell >= 1 - 1e-9
            assert f == 1 or (f - 1) * px_per_cell < 1  # the smallest such factor
            shown = layer.image.get_array()
            assert shown.shape == (-(-900 // f), -(-1200 // f))
            x0, x1, y0, y1 = layer.image.get_extent()
            assert (x0, y0) == (0, 0) and x1 >= 1200 and y1 >= 900
        assert isinstance(layer, ClassLayer)
    finally:
        plt.close(fig)


def test_blitted_frames_are_the_fully_drawn_frames():
    from securezone.viz.mission import _render_frames
    from securezone.world.grid import Grid, rasterize
    from securezone.world.sea import builtin_world

    w = builtin_world("biscay")
    g = Grid.covering(w.bounds, 4000.0)
    wr = rasterize(g, w.geometry)
    rng = np.random.default_rng(0)
    K = 4
    times = np.arange(K) * 3600.0
    positions = rng.uniform([g.x0, g.y0], [g.x0 + g.nx * g.h, g.y0 + g.ny * g.h], (K, 7, 2))

    def masks(k):
        secure = wr.inner & (np.arange(g.nx)[None, :] < (k + 1) * g.nx // (K + 1))
        return secure, (wr.inner & ~secure & (np.arange(g.ny)[:, None] < g.ny // 2))

    def curve(t):
        return np.array([[g.x0, g.y0], [g.x0 + t, g.y0 + t]])

    kw = dict(curve=curve, open_boundary=False, title="t")
    fast = _render_frames(w, wr, times, positions, masks, np.arange(K), blit=True, **kw)
    full = _render_frames(w, wr, times, positions, masks, np.arange(K), blit=False, **kw)
    for a, b in zip(fast, full, strict=True):
        assert a.shape == b.shape
        # antialiased edges may round differently where an artist is drawn alone
        diff = np.abs(a.astype(int) - b.astype(int)).max(axis=2)
        assert (diff > 8).mean() < 1e-3
