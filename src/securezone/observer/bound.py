r"""The guaranteed set-membership observer of the paper's equation (2), on a raster.

The paper's observer is

.. math:: X(t_k) = O \cap \big(X(t_{k-1}) + \bar v\,(t_k - t_{k-1})\,\mathbb D\big)
          \cap \bigcap_i g_{a_i(t_k)}^{-1}([d, \infty]),\qquad X(t_0) = O \setminus \bigcup_i D(a_i(t_0), d)

(eq. 2 with F = D(0, vbar), eq. 11 and 12), and the secure zone is S = O \ X (eq. 3).

Inner approximation of S (guaranteed)
-------------------------------------
Per cell c (a closed square) we keep ``T(c) <= dist(c, X)``, exact in the continuum:

1. dilation by ``r = vbar dt`` (eq. 2): ``dist(c, X + rD) = max(dist(c, X) - r, 0)``,
   so ``T <- T - r`` loses nothing and does not depend on the grid: the front moves
   at exactly vbar for any ``r`` (0.1 cell or 3.7 cells) and in every direction;
2. detection disks: a cell wholly inside a disk of radius ``d`` centred at ``a`` is
   at least ``d - max_{p in c} |p - a|`` from the unseen part, so
   ``T <- max(T, d - farthest corner)``;
3. re-tightening: X lies in the union of the cells with ``T = 0``, so ``T`` is at
   least the gap between the cell and the nearest such cell (this picks up the
   thickness of a barrier of overlapping disks and of cleared regions);
4. O: cells that do not touch O are never in X (``T = +inf``); cells that touch it
   are treated as sea (outer raster of O).

A cell is reported secure when ``T > 0``. Step 3 runs lazily: only on cells whose
``T`` would reach 0 in the current step (``0 < T <= r``), searched exactly in order of
gap, with a tile-level bound for cells far from X, so the step costs what the front
of X costs, not what the grid costs.

Outer approximation of S
------------------------
Per cell centre p we keep ``U(p) >= sd(p, X)``, the signed distance (negative inside
X), clamped at ``-Kp`` (a lower bound of the centre's distance to the outside of O):
``U <- U - r`` for the dilation, ``U <- +inf`` inside an outer disk of radius
``d + E`` and ``U >= -dist(p, disk)`` around it, and the 1-Lipschitz relaxation
``U(p) <= U(q) + |p - q|``. A cell whose centre has ``U < -h / sqrt(2)`` is wholly
inside X; every other cell of O belongs to the outer approximation of S.

Both fields are stored against the cumulative reach ``R = sum r`` (see
:mod:`securezone.observer.kernels`), so the dilation costs nothing.

Why one module of over 600 lines: the settings, the frozen model, the state and the
pure ``init``/``step`` of eq. (2) are one contract (what a step may read and write); the
kernels are in :mod:`.kernels` and :mod:`.eager`, the passes in :mod:`.pipeline`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from ..errors import InputError, warn_input
from ..world.buckets import bucket_points
from ..world.grid import CoastCells, Grid, WorldRaster, boundary_cells, lazy_zeros
from . import eager as EG
from . import kernels as K
from .kernels import TILE

NEAR_CELLS = 16  # the re-tightening searches cell by cell up to here, by blocks beyond
#: Cells of cumulative reach after which both fields are re-based (float32 then keeps
#: bounds to 2.4e-4 cell; see kernels.rebase)
REBASE_CELLS = 4096.0


@dataclass(frozen=True)
class ObserverSettings:
    """Settings of the guaranteed observer.

    Parameters
    ----------
    detection_range
        Detection range ``d`` of each robot (metres, eq. 11).
    intruder_speed
        Maximum intruder speed ``vbar`` (m/s, eq. 13).
    position_error
        Bound ``E`` on each robot's position error (metres): what a robot is known to
        have seen shrinks to a disk of radius ``d - E``; for the outer approximation
        it may have seen up to ``d + E``.
    scale_min, scale_max
        Bounds of the map projection's linear scale factor over the world (1 in a
        metric frame): ranges are multiplied by ``scale_min`` and speeds by
        ``scale_max`` for the inner approximation, and the other way round for the
        outer one.
    open_boundary
        Optional line (metric frame) through which intruders may enter at any time.
    open_boundary_margin
        Metres within which the true open boundary lies from ``open_boundary`` (the
        chord error of a projected lon/lat line): every cell that near is a source.
    search_cells
        Radius (cells) of the re-tightening search (rounded up to whole blocks of
        ``kernels.BLOCK`` cells); beyond it, the tile-level gap bounds the distance.
    occlusion
        :class:`securezone.observer.visibility.Occlusion`: land blocks detection, and
        a robot with land within ``d`` raises the inner bound on the cells it can see
        (line of sight) instead of its whole disk; ``None``: the paper's plain disks.
    eager_parallel
        Run the eager re-tightening's independent searches in parallel
        (:func:`securezone.observer.eager.retighten_near_parallel`; the default): as
        guaranteed as the serial pass, and 1.5x faster on two idle cores on the Bay of
        Biscay at 250 m (both passes 116 s against 174 s), but not the same bounds to the
        bit (a few cells a step end a few hundredths of a cell lower, more end higher;
        on the 1 km mission the forward pass is the same and the backward one secures
        65 km² more over its 719 samples). ``False``: the serial pass.
    union_geometry
        With line of sight: a partly hidden cell of X that no robot sees whole is also
        tried against the union of the robots' visible sets in vector geometry
        (:func:`securezone.observer.visibility.union_raise`: islets and thin capes that
        robots see from several sides; up to twice the observer's time on the built-in
        missions, for no measurable change of their results: off by default);
        ``False``: one robot must see each sub-square.
    """

    detection_range: float
    intruder_speed: float
    position_error: float = 0.0
    scale_min: float = 1.0
    scale_max: float = 1.0
    open_boundary: object | None = None
    open_boundary_margin: float = 0.0
    search_cells: int = 64
    occlusion: object | None = None
    eager_parallel: bool = True
    union_geometry: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.detection_range) and self.detection_range > 0):
            raise InputError(
                f"detection range must be a positive number of metres, got {self.detection_range!r}"
            )
        if not (math.isfinite(self.intruder_speed) and self.intruder_speed >= 0):
            raise InputError(f"intruder speed must be >= 0 m/s, got {self.intruder_speed!r}")
        if not (math.isfinite(self.position_error) and 0 <= self.position_error):
            raise InputError(f"position error must be >= 0 m, got {self.position_error!r}")
        if not (0 < self.scale_min <= 1 <= self.scale_max):
            raise InputError(
                "projection scale factors must satisfy 0 < scale_min <= 1 <= scale_max"
            )

    @property
    def inner_range(self) -> float:
        return max(self.detection_range - self.position_error, 0.0) * self.scale_min

    @property
    def outer_range(self) -> float:
        return (self.detection_range + self.position_error) * self.scale_max

    @property
    def inner_speed(self) -> float:
        return self.intruder_speed * self.scale_max

    @property
    def outer_speed(self) -> float:
        return self.intruder_speed * self.scale_min


@dataclass(frozen=True)
class ObserverModel:
    """Static data of one world and settings (the parts of the problem that do not move)."""

    world: WorldRaster
    settings: ObserverSettings
    clamp_level: np.ndarray  # uint8 level of the clamp (lower bound of centre-to-outside-of-O
    # distance, see kernels.kp_of)
    clamp_max: float  # positive outer bounds are stored below clamp_level <= clamp_max
    xin_threshold: float
    tiles_i: np.ndarray
    tiles_j: np.ndarray
    ntiles: tuple[int, int]
    mouth_i: np.ndarray
    mouth_j: np.ndarray
    mouth_pts: np.ndarray  # (m, 2) sample points of the open boundary
    n_inner: np.ndarray  # O-inner cells per tile
    n_outer: np.ndarray  # cells touching O per tile
    tile_cells: np.ndarray  # cells per tile (fewer at the grid's far edges)
    coastal_tiles: np.ndarray  # tiles with cells whose Xin test depends on the last reach
    off_di: np.ndarray  # cell offsets of the near search, in order of gap
    off_dj: np.ndarray
    off_g: np.ndarray
    off_near: float
    boff_di: np.ndarray
    boff_dj: np.ndarray
    block_offset_gap: np.ndarray
    boff_complete: float
    coast_cells: CoastCells
    outer_bits: np.ndarray  # np.packbits(world.outer, axis=1): the possible set of an unsecured tile

    @property
    def grid(self) -> Grid:
        return self.world.grid

    @property
    def coast(self) -> tuple:
        """The coastal-cell tables the kernels take (:class:`securezone.world.grid.CoastCells`)."""
        return self.coast_cells.tables

    def search_tables(self, bmin: np.ndarray) -> K.SearchTables:
        """The re-tightening search's tables (:class:`~.kernels.SearchTables`)."""
        return K.SearchTables(self.off_di, self.off_dj, self.off_g, float(self.off_near), bmin,
                              self.boff_di, self.boff_dj, self.block_offset_gap,
                              float(self.boff_complete))

    @classmethod
    def build(cls, world: WorldRaster, settings: ObserverSettings) -> ObserverModel:
        grid = world.grid
        h = grid.h
        sure = (settings.detection_range - settings.position_error) * settings.scale_min - math.sqrt(2) * h
        if sure <= 0:  # no cell fits in a disk: only re-tightening could prove anything
            warn_input(f"cells of {h:g} m are too coarse for a range of {settings.detection_range:g} m: a "
                       "detection disk holds no whole sea cell, so only cells cut by the coast can be "
                       "proven secure; use "
                       f"cells of at most {(settings.detection_range - settings.position_error) / 3:.3g} m")
        nti = -(-grid.ny // TILE)
        ntj = -(-grid.nx // TILE)
        ti, tj = np.mgrid[0:nti, 0:ntj]
        di, dj, gg, near = K.gap_offsets(NEAR_CELLS)
        # whole multiples of 8 cells, as with the first 8-cell blocks (same results)
        mb = -(-settings.search_cells // 8) * (8 // K.BLOCK)
        bdi, bdj, blb, bcomplete = K.block_offsets(mb)
        mi = mj = np.zeros(0, np.int64)
        pts = np.zeros((0, 2))
        if settings.open_boundary is not None:
            ob = settings.open_boundary
            pad = max(1e-6 * h, settings.open_boundary_margin)
            mask = boundary_cells(grid, ob.buffer(pad)) & world.outer
            mi, mj = np.nonzero(mask)
            # sample points of the line (on the boundary of O, so in the closed O), h/4 apart
            import shapely

            n = max(int(math.ceil(ob.length / (h / 4))), 2)
            p = shapely.line_interpolate_point(ob, np.linspace(0, ob.length, n))
            pts = shapely.get_coordinates(p).reshape(-1, 2)
            pi, pj = grid.cell_of(pts[:, 0], pts[:, 1])
            ok = (pi >= 0) & (pi < grid.ny) & (pj >= 0) & (pj < grid.nx)
            ok[ok] = world.outer[pi[ok], pj[ok]]
            pts = pts[ok]
        Kp = np.empty(grid.shape, np.uint8)
        ninner = np.zeros((nti, ntj), np.int64)
        nouter = np.zeros((nti, ntj), np.int64)
        coastal_tiles = np.zeros((nti, ntj), bool)
        K.clamp_field(world.inner, world.outer, h, Kp, ninner, nouter, coastal_tiles)
        return cls(
            n_inner=ninner,
            n_outer=nouter,
            tile_cells=np.outer(
                np.minimum(TILE, grid.ny - TILE * np.arange(nti)),
                np.minimum(TILE, grid.nx - TILE * np.arange(ntj)),
            ),
            coastal_tiles=coastal_tiles,
            coast_cells=world.coast if world.coast is not None else CoastCells.empty(grid.shape),
            outer_bits=np.packbits(world.outer, axis=1),
            off_di=di,
            off_dj=dj,
            off_g=gg,
            off_near=near,
            boff_di=bdi,
            boff_dj=bdj,
            block_offset_gap=blb,
            boff_complete=bcomplete,
            world=world,
            settings=settings,
            clamp_level=Kp,
            clamp_max=2.5 * h,
            xin_threshold=h / math.sqrt(2.0) * (1 + 1e-9),
            tiles_i=ti.ravel().astype(np.int64),
            tiles_j=tj.ravel().astype(np.int64),
            ntiles=(nti, ntj),
            mouth_i=mi.astype(np.int64),
            mouth_j=mj.astype(np.int64),
            mouth_pts=pts,
        )


@dataclass
class ObserverState:
    """The observer's state after the sample at time ``t`` (index ``k``).

    ``E``, ``G`` and the tile summaries are owned by the state; :func:`step` copies
    them unless told to work in place.
    """

    t: float
    k: int
    inner_reach: float  # cumulative inner reach (metres)
    outer_reach: float  # cumulative outer reach (metres)
    outer_step_last: float  # outer reach of the last step (the Y-clamp of the Xin test)
    inner_field: np.ndarray
    outer_field: np.ndarray  # the outer bound F stored as F + Kp (see kernels)
    tile_inner_min: np.ndarray
    tile_inner_max: np.ndarray
    tile_area_inner: np.ndarray
    tile_outer_min: np.ndarray
    tile_area_outer: np.ndarray
    tile_cells_in_x: np.ndarray
    left_x: np.ndarray  # uint8: 0 while the cell's sea part is known wholly in X, 1 once touched
    dirty: np.ndarray
    block_min: np.ndarray | None = None  # smallest E per block (exact: counted, or kept by the lazy pass)
    tile_gap: np.ndarray | None = None  # tile gaps to X at the end of the last step
    #: uint16 scratch: cells already visited at this step (stamped ``2 k + 1`` and
    #: ``2 k + 2`` at sample k; values recycle every 32,767 samples: a stale match only
    #: skips a raise, which is safe). Owned by the state, so that a step with
    #: ``inplace=False`` leaves its input (and the frozen model) untouched.
    stamp: np.ndarray | None = None
    #: Line of sight (docs/visibility.md "Sub-squares of partly hidden cells"): for a cell
    #: of X that meets a disk but no robot sees whole, the bits of its ``CSUB x CSUB``
    #: sub-squares that may hold X (uint64), valid only where ``subcell_sample`` holds
    #: the sample index it was written at plus one (0: never written).
    subcell_mask: np.ndarray | None = None
    subcell_sample: np.ndarray | None = None
    #: int32 scratch of the parallel eager pass's gap transform (zero between steps:
    #: :func:`securezone.observer.eager.retighten_near_parallel`).
    gap_scratch: np.ndarray | None = None
    #: uint64 a tile: the 8 x 8 blocks where no outer bound can change until a raise
    #: (:func:`securezone.observer.kernels.outer_relax`; None: none known)
    outer_deep: np.ndarray | None = None

    def copy(self) -> ObserverState:
        return replace(
            self,
            inner_field=self.inner_field.copy(),
            outer_field=self.outer_field.copy(),
            tile_inner_min=self.tile_inner_min.copy(),
            tile_inner_max=self.tile_inner_max.copy(),
            tile_area_inner=self.tile_area_inner.copy(),
            tile_outer_min=self.tile_outer_min.copy(),
            tile_area_outer=self.tile_area_outer.copy(),
            tile_cells_in_x=self.tile_cells_in_x.copy(),
            left_x=self.left_x.copy(),
            dirty=self.dirty.copy(),
            block_min=self.block_min.copy(),
            stamp=None if self.stamp is None else self.stamp.copy(),
            subcell_mask=None if self.subcell_mask is None else self.subcell_mask.copy(),
            subcell_sample=None if self.subcell_sample is None else self.subcell_sample.copy(),
            gap_scratch=None,  # (zero between steps: made again when needed)
            outer_deep=None if self.outer_deep is None else self.outer_deep.copy(),
        )


def _tile_gap(model: ObserverModel, tmin: np.ndarray, R: float) -> np.ndarray:
    """Gap (m) from each tile to the nearest tile that may hold a cell of X (``tmin <= R``)."""
    xt = tmin <= R
    if not xt.any():
        return np.full(model.ntiles, 1e30)
    dil = ndimage.binary_dilation(xt, structure=np.ones((3, 3), bool))
    return ndimage.distance_transform_edt(~dil) * (TILE * model.grid.h)


def _retighten_near(model: ObserverModel, state: ObserverState, px, py, touched) -> None:
    state.tile_gap = None  # a gap from an older step (smaller reach) would be too large
    if not len(px):
        return
    g = model.grid
    s = model.settings
    tg = _tile_gap(model, state.tile_inner_min, state.inner_reach)  # stale tmin only flags more tiles: safe
    # the next step's lazy pass needs the same set (tmin only grows until then: safe)
    state.tile_gap = tg
    reach = s.inner_range + 2 * g.h
    sval = 2 * (state.k % 32767) + 2
    # the search from each cell's exact gap to X (the same bounds as the cell-by-cell
    # K.retighten_near); optionally the searches no other one reads in parallel
    extra = ()
    if s.eager_parallel:
        if state.gap_scratch is None:
            state.gap_scratch = lazy_zeros(g.shape, np.int32)
        extra = (state.gap_scratch,)
    eager = EG.retighten_near_parallel if s.eager_parallel else EG.retighten_near
    eager(
        state.inner_field,
        state.inner_reach,
        px,
        py,
        reach,
        g.x0,
        g.y0,
        g.h,
        tg,
        EG.ring_offsets(model.boff_complete),
        model.boff_complete,
        8 * g.h,
        EG.edt_margin(reach / g.h, model.boff_complete),
        touched,
        state.stamp,
        np.uint16(sval),
        model.coast,
        *extra,
    )


def _positions(positions) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(p).all():
        raise InputError("robot positions must be finite numbers")
    return np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])


def _tiles(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ti, tj = np.nonzero(mask)
    return ti.astype(np.int64), tj.astype(np.int64)


def _outer_sources(model: ObserverModel, state: ObserverState, px, py, dirty) -> None:
    pts = model.mouth_pts
    if len(pts) == 0:
        return
    d_out = model.settings.outer_range
    if len(px):
        dd = np.min(np.hypot(pts[:, :1] - px[None, :], pts[:, 1:] - py[None, :]), axis=1)
        pts = pts[dd > d_out]
    if len(pts):
        g = model.grid
        K.outer_sources(
            state.outer_field,
            model.clamp_level,
            state.outer_reach,
            np.ascontiguousarray(pts[:, 0]),
            np.ascontiguousarray(pts[:, 1]),
            g.x0,
            g.y0,
            g.h,
            dirty,
        )


def _error_groups(settings: ObserverSettings, n: int, errors) -> list[tuple[np.ndarray, float]]:
    """Robots grouped by position error: ``[(index array, error_m), ...]``.

    ``errors`` (``(n,)`` metres or ``None``) are per-robot bounds for this sample (a
    drifting robot, :mod:`securezone.fleet.failures`); each robot uses
    ``max(settings.position_error, errors[i])``.
    """
    if errors is None or n == 0:
        return [(np.arange(n), settings.position_error)]
    e = np.maximum(np.asarray(errors, np.float64).reshape(-1), settings.position_error)
    if e.shape != (n,) or not np.isfinite(e).all():
        raise InputError(f"position errors must be {n} finite numbers of metres, one a robot")
    return [(np.flatnonzero(e == v), float(v)) for v in np.unique(e)]


def _group(settings: ObserverSettings, px, py, idx, err: float, ngroups: int):
    """Settings with this group's position error, and its robots' coordinates."""
    s = settings if err == settings.position_error else replace(settings, position_error=err)
    if ngroups == 1:
        return s, px, py
    return s, np.ascontiguousarray(px[idx]), np.ascontiguousarray(py[idx])


def _observe_disks(
    model: ObserverModel, state: ObserverState, px, py, footprints, errors=None,
    step_reach: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the detections of one sample to both bounds; return touched tile masks.

    A robot known to within ``E_i`` (``errors``) raises the inner bound on its disk of
    ``(d - E_i) scale_min`` (nothing when ``E_i >= d``) and cuts the outer bound with
    ``(d + E_i) scale_max`` (eq. 11 on the safe side of each approximation).
    ``step_reach``: the inner dilation of this step (``inf`` at the first sample), for
    the line-of-sight sub-squares (:func:`_observe_visible`).
    """
    g = model.grid
    touched = np.zeros(model.ntiles, dtype=bool)
    dirty = np.zeros(model.ntiles, dtype=bool)
    # The open boundary is a permanent source of X for the inner bound (an intruder
    # may arrive there at any step): never raised, and it caps every raise.
    ci, cj = model.mouth_i, model.mouth_j
    if len(ci):
        K.apply_sources(state.inner_field, state.inner_reach, ci, cj, touched, state.block_min)
    groups = _error_groups(model.settings, len(px), errors)
    sval = 2 * (state.k % 32767) + 1
    for gi, (idx, err) in enumerate(groups):
        s, gx, gy = _group(model.settings, px, py, idx, err, len(groups))
        if gi:  # the stamp says "done at this step": another group's radius must redo the cells
            state.stamp[:] = 0
        dpx, dpy = gx, gy  # robots whose footprint is the plain disk
        if len(gx) and s.inner_range > 0 and s.occlusion is not None:
            # the sub-square reach reads the bounds before this sample's detections
            reach = step_reach if len(groups) == 1 else -1.0
            dpx, dpy = _observe_visible(model, state, gx, gy, touched, s, reach)
        if len(dpx) and s.inner_range > 0:
            order, bstart, bend, bsize, bx0, by0 = _buckets(dpx, dpy, s.inner_range, g)
            K.seen_raise(
                state.inner_field,
                state.inner_reach,
                dpx,
                dpy,
                s.inner_range,
                g.x0,
                g.y0,
                g.h,
                touched,
                ci,
                cj,
                order,
                bstart,
                bend,
                bsize,
                bx0,
                by0,
                state.stamp,
                np.uint16(sval),
                model.coast,
            )
    _outer_sources(model, state, px, py, dirty)
    for idx, err in groups:
        s, gx, gy = _group(model.settings, px, py, idx, err, len(groups))
        if len(gx):
            K.outer_cut(
                state.outer_field, model.clamp_level, state.left_x, state.outer_reach, gx, gy,
                s.outer_range, model.clamp_max, g.x0, g.y0, g.h, dirty, _outer_deep(model, state),
            )
    for fp in footprints or ():
        _apply_footprint(model, state, fp, touched, dirty)
    return touched, dirty


def _observe_visible(model: ObserverModel, state: ObserverState, px, py, touched, s=None,
                     step_reach: float = -1.0):
    """Line-of-sight raise for the robots with land within reach; returns the others.

    ``s``: the settings with these robots' position error (default the model's).
    ``step_reach``: this step's inner dilation (``inf`` at the first sample; negative:
    the bounds were already raised at this sample, so the sub-squares of partly hidden
    cells are not carried from the last sample, see :func:`.visibility.los_raise`)."""
    from .visibility import SubcellState, los_raise, union_raise

    s = model.settings if s is None else s
    g = model.grid
    coast = s.occlusion.coast
    err = s.position_error * s.scale_max  # the position error in the metric frame
    near = coast.near(px, py, s.inner_range + 2.0 * err)
    if not near.any():
        return px, py
    if state.subcell_mask is None:
        state.subcell_mask = lazy_zeros(g.shape, np.uint64)
        state.subcell_sample = lazy_zeros(g.shape, np.int32)
    sub = SubcellState(state.subcell_mask, state.subcell_sample, np.int32(state.k), float(step_reach))
    npx, npy = np.ascontiguousarray(px[near]), np.ascontiguousarray(py[near])
    wedges, first, kept = los_raise(
        state.inner_field, state.inner_reach, npx, npy,
        s.inner_range, err, g.x0, g.y0, g.h, touched, model.mouth_i, model.mouth_j,
        *coast.args(), coast.estamp, model.coast, sub,
    )
    far = ~near
    fpx, fpy = np.ascontiguousarray(px[far]), np.ascontiguousarray(py[far])
    if len(kept) and s.union_geometry:
        # what no robot sees whole but the robots may see together (islets, thin capes)
        union_raise(state.inner_field, state.inner_reach, npx, npy, s.inner_range, g, model.coast,
                    sub, wedges, first, kept, touched, fpx, fpy)
    return fpx, fpy


def _buckets(px, py, radius, grid: Grid):
    """Robots sorted into square buckets of side >= 2 radius (CSR over a bucket grid)."""
    # The bucket grid covers the robots only (plus one bucket): the cells visited lie
    # within ``radius`` of a robot, and the kernel clamps bucket ranges to the grid.
    bsize = max(2.0 * radius, 32 * grid.h)
    bx0 = float(px.min()) - bsize
    by0 = float(py.min()) - bsize
    nbx = int(np.floor((px.max() - bx0) / bsize)) + 2
    nby = int(np.floor((py.max() - by0) / bsize)) + 2
    order, start = bucket_points(px, py, bx0, by0, bsize, nbx, nby)
    start, end = start[:-1], start[1:]
    return order, start.reshape(nby, nbx), end.reshape(nby, nbx), bsize, bx0, by0


def _apply_footprint(model: ObserverModel, state: ObserverState, fp, touched, dirty) -> None:
    """A non-disk sensor given by its cells: ``inside`` (certainly seen) and ``touch``.

    Inside cells are raised by their gap to the nearest cell not certainly seen
    (outside the window counts as not seen); touched centres get ``U = +inf`` and
    the centres around them ``U >= -(distance to the touched cells' squares)``.
    """
    g = model.grid
    i0, j0, inside, touch = fp.cells(g)
    inside = np.asarray(inside, bool)
    touch = np.asarray(touch, bool) | inside
    a, b = inside.shape
    i0, j0 = int(i0), int(j0)
    # clip to the grid
    ia, ja = max(i0, 0), max(j0, 0)
    ib, jb = min(i0 + a, g.ny), min(j0 + b, g.nx)
    if ia >= ib or ja >= jb:
        return
    ins = inside[ia - i0 : ib - i0, ja - j0 : jb - j0]
    tou = touch[ia - i0 : ib - i0, ja - j0 : jb - j0]
    if ins.any():
        pad = np.pad(ins, 1, constant_values=False)
        notseen = ~pad
        dil = ndimage.binary_dilation(notseen, structure=np.ones((3, 3), bool))
        gap = ndimage.distance_transform_edt(~dil)[1:-1, 1:-1] * g.h
        sub = state.inner_field[ia:ib, ja:jb]
        val = np.where(ins & (sub != np.inf), gap, 0.0)
        cand = (state.inner_reach + val).astype(np.float32)
        cand = np.where(cand.astype(np.float64) > state.inner_reach + val, np.nextafter(cand, -np.inf), cand)
        upd = ins & (val > 0) & (cand > sub)
        if len(model.mouth_i):
            upd &= ~_window_mask(model.mouth_i, model.mouth_j, ia, ib, ja, jb)
        sub[upd] = cand[upd]
        touched[ia // TILE : (ib - 1) // TILE + 1, ja // TILE : (jb - 1) // TILE + 1] = True
    if tou.any():
        kpad = int(math.ceil(model.clamp_max / g.h)) + 1
        pa, pb = max(ia - kpad, 0), min(ib + kpad, g.ny)
        qa, qb = max(ja - kpad, 0), min(jb + kpad, g.nx)
        big = np.zeros((pb - pa, qb - qa), bool)
        big[ia - pa : ib - pa, ja - qa : jb - qa] = tou
        # centre-to-square distance >= centre-to-centre distance - h/sqrt(2)
        dist = ndimage.distance_transform_edt(~big) * g.h - g.h / math.sqrt(2.0)
        xs = state.left_x[pa:pb, qa:qb]
        xs[big] = 1  # touched cells are no longer known wholly in X
        Gs = state.outer_field[pa:pb, qa:qb]  # F + Kp
        lev = model.clamp_level[pa:pb, qa:qb]
        kpm = np.where(lev > 0, (lev.astype(np.float64) - 0.5) * g.h, 0.0)
        fin = (lev > 0) & (Gs != np.inf)
        Gs[fin & big] = np.inf
        ring = fin & ~big & (dist < model.clamp_max)
        want = state.outer_reach - np.maximum(dist, 0.0) + kpm  # G for U >= -(distance to the cells)
        lb = want.astype(np.float32)
        lb = np.where(lb.astype(np.float64) < want, np.nextafter(lb, np.inf), lb)
        upd = ring & (lb > Gs)
        Gs[upd] = lb[upd]
        dirty[pa // TILE : (pb - 1) // TILE + 1, qa // TILE : (qb - 1) // TILE + 1] = True
        # bounds raised: the tiles' blocks are no longer known deep (kernels.outer_relax)
        _outer_deep(model, state)[pa // TILE : (pb - 1) // TILE + 1, qa // TILE : (qb - 1) // TILE + 1] = 0


def _window_mask(mi, mj, ia, ib, ja, jb):
    m = np.zeros((ib - ia, jb - ja), bool)
    ok = (mi >= ia) & (mi < ib) & (mj >= ja) & (mj < jb)
    m[mi[ok] - ia, mj[ok] - ja] = True
    return m


def _outer_deep(model: ObserverModel, state: ObserverState) -> np.ndarray:
    """The state's deep flags of the outer bound (made, none set, when missing)."""
    if state.outer_deep is None:
        state.outer_deep = np.zeros(model.ntiles, np.uint64)
    return state.outer_deep


def _relax(
    model: ObserverModel, state: ObserverState, dirty: np.ndarray, passes: int
) -> np.ndarray:
    """Lipschitz relaxation of the outer bound; returns the tiles where values changed."""
    # the front of Xin (tiles holding both Xin and other cells of O), where positive
    # bounds must be re-derived at every step, plus what changed or was cut
    front = (state.tile_cells_in_x > 0) & (state.tile_cells_in_x < model.n_inner)
    cur = dirty | state.dirty | front
    changed_any = np.zeros(model.ntiles, bool)
    changed = np.zeros(model.ntiles, bool)
    edge = np.zeros(model.ntiles, bool)
    foot = np.ones((3, 3), bool)
    nxt = cur
    deep = _outer_deep(model, state)
    for _ in range(passes):
        if not cur.any():
            break
        ti, tj = _tiles(cur)
        K.outer_relax(state.outer_field, model.clamp_level, state.outer_reach, ti, tj, model.grid.h,
            changed, edge, deep)
        changed &= cur
        edge &= cur
        changed_any |= changed
        nxt = changed | (ndimage.binary_dilation(edge, structure=foot) if edge.any() else edge)
        cur = nxt.copy()
        changed[:] = False
        edge[:] = False
    # keep relaxing next step where values were still moving, and where disks cut
    state.dirty = nxt | dirty
    return changed_any


def _recount(model: ObserverModel, state: ObserverState, tiles: np.ndarray) -> None:
    w = model.world
    if tiles.any():
        ti, tj = _tiles(tiles)
        K.tile_stats_inner(
            state.inner_field, state.inner_reach, ti, tj, w.inner, w.boundary_fraction,
            state.tile_inner_min, state.tile_inner_max, state.tile_area_inner, state.block_min,
        )
        K.tile_stats_outer(
            state.outer_field,
            model.clamp_level,
            state.left_x,
            state.outer_reach,
            model.xin_threshold,
            state.outer_step_last,
            ti,
            tj,
            w.inner,
            w.boundary_fraction,
            w.outer,
            state.tile_outer_min,
            state.tile_area_outer,
            state.tile_cells_in_x,
            model.grid.h,
        )


def _initial_block_min(outer: np.ndarray) -> np.ndarray:
    """The smallest ``E`` of each block at ``X(t0) = O``: 0 where a cell meets O, ``+inf``
    where none does (exact from the start: the lazy pass keeps the minima of the blocks
    it raises and reads the others as they are)."""
    ny, nx = outer.shape
    b = K.BLOCK
    pad = np.zeros((-(-ny // b) * b, -(-nx // b) * b), bool)
    pad[:ny, :nx] = outer
    meets = pad.reshape(pad.shape[0] // b, b, pad.shape[1] // b, b).any(axis=(1, 3))
    return np.where(meets, np.float32(0.0), K.INF32).astype(np.float32)


def init(model: ObserverModel, t0: float, positions, footprints=None, *, errors=None) -> ObserverState:
    """The observer at the first sample: ``X(t0) = O`` minus what is seen at ``t0``.

    ``errors``: optional ``(n,)`` per-robot position-error bounds (m) at ``t0``, see
    :func:`step`."""
    w = model.world
    # zeros are X(t0) = O on cells wholly in O: only tiles with other cells are written
    E = lazy_zeros(model.grid.shape, np.float32)
    G = lazy_zeros(model.grid.shape, np.float32)
    left = lazy_zeros(model.grid.shape, np.uint8)
    ti, tj = _tiles(model.n_inner < model.tile_cells)
    K.initial_fields(w.outer, model.clamp_level, E, G, ti, tj)
    nt = model.ntiles
    state = ObserverState(
        t=float(t0),
        k=0,
        inner_reach=0.0,
        outer_reach=0.0,
        outer_step_last=0.0,
        inner_field=E,
        outer_field=G,
        tile_inner_min=np.zeros(nt),
        tile_inner_max=np.zeros(nt),
        tile_area_inner=np.zeros(nt),
        tile_outer_min=np.zeros(nt),
        tile_area_outer=np.zeros(nt),
        tile_cells_in_x=np.zeros(nt, np.int64),
        left_x=left,
        dirty=np.zeros(nt, bool),
        block_min=_initial_block_min(w.outer),
        stamp=lazy_zeros(model.grid.shape, np.uint16),
    )
    # tile statistics of X(t0) = O before detections, without reading the cells
    has = model.n_outer > 0
    state.tile_inner_min[:] = np.where(has, 0.0, np.inf)
    state.tile_inner_max[:] = np.where(has, 0.0, -np.inf)
    state.tile_outer_min[:] = np.inf
    state.tile_cells_in_x[:] = model.n_outer
    px, py = _positions(positions)
    touched, dirty = _observe_disks(model, state, px, py, footprints, errors)
    _recount(model, state, touched)
    _retighten_near(model, state, px, py, touched)
    passes = 2
    changed = _relax(model, state, dirty, passes)
    _recount(model, state, touched | dirty | changed | state.dirty)
    return state


def step(
    model: ObserverModel,
    state: ObserverState,
    t: float,
    positions,
    footprints=None,
    *,
    inplace: bool = False,
    errors=None,
) -> ObserverState:
    """One sample of eq. (2): dilate by ``vbar (t - t_prev)``, intersect with O, remove
    what the robots see at ``t``.

    Parameters
    ----------
    model
        Static data (:meth:`ObserverModel.build`).
    state
        State after the previous sample.
    t
        Sample time, strictly after ``state.t``.
    positions
        ``(n, 2)`` robot positions (metric frame) at ``t``; ``n`` may be 0.
    footprints
        Optional non-disk sensors, objects with ``cells(grid) -> (i0, j0, inside, touch)``.
    inplace
        Update ``state``'s arrays instead of copying them (what the runner does).
    errors
        Optional ``(n,)`` position-error bounds (m) of these robots at ``t`` (e.g. a
        drifting robot, :mod:`securezone.fleet.failures`); each robot uses the larger of its
        own and ``settings.position_error``: its inner disk shrinks to ``d - E_i``
        (none when ``E_i >= d``), its outer disk grows to ``d + E_i``.

    Long because the steps of eq. (2) (lazy re-tightening, dilation, detections,
    relaxation, recount, re-basing) share the state in this order; each is a named
    helper or kernel.
    """
    if not t > state.t:
        raise InputError(f"sample times must increase: got t={t!r} after t={state.t!r}")
    st = state if inplace else state.copy()
    st.k += 1  # the sample this step computes (init is sample 0): its own stamp values
    s = model.settings
    g = model.grid
    dt = float(t) - st.t
    r = s.inner_speed * dt
    ro = s.outer_speed * dt
    # 1. re-tighten the cells that this dilation would bring into X (lazy step 3)
    risky = (st.tile_inner_min - st.inner_reach <= r) & (st.tile_inner_max > st.inner_reach)
    kept = None  # tiles at risk whose statistics the lazy pass kept (none of their cells fell)
    if risky.any():
        tg = st.tile_gap if st.tile_gap is not None else _tile_gap(model, st.tile_inner_min, st.inner_reach)
        ti, tj = _tiles(risky)
        tables = model.search_tables(st.block_min)
        # retighten reads a block's gap only against the search radius (in blocks)
        cap = K.radius_blocks(tables.complete)
        fell = np.zeros(model.ntiles, bool)
        lo = np.full(model.ntiles, np.inf)
        hi = np.full(model.ntiles, -np.inf)
        K.retighten(
            st.inner_field,
            st.inner_reach,
            r,
            ti,
            tj,
            tg,
            EG.block_gaps_near(st.block_min, st.inner_reach, ti, tj, cap),
            tables,
            g.h,
            model.coast,
            (fell, lo, hi),
        )
        kept = risky & ~fell  # (fell is only written for the tiles at risk)
    # 2. the dilation itself is free: only the cumulative reach moves
    st.inner_reach += r
    st.outer_reach += ro
    # coastal cells (Kp = h/2) pass the Xin test only when the last reach exceeds
    # thr - h/2: when that flips, their tiles must be recounted
    flip = (st.outer_step_last > model.xin_threshold - 0.5 * g.h) != (ro > model.xin_threshold - 0.5 * g.h)
    st.outer_step_last = ro
    # 3. detections, then the eager re-tightening around the robots
    px, py = _positions(positions)
    touched, dirty = _observe_disks(model, st, px, py, footprints, errors, step_reach=r)
    _retighten_near(model, st, px, py, touched)
    passes = max(1, int(math.ceil(ro / (2 * g.h))))  # a pass carries bounds 2 cells
    changed = _relax(model, st, dirty, passes)
    # 4. tiles where the outer front crosses cells during this step
    crossing = st.tile_outer_min - st.outer_reach < -model.xin_threshold
    recount = touched | changed | dirty | crossing
    if kept is not None:
        # what the lazy pass kept; a tile also raised or changed since is counted again
        st.tile_inner_min[kept] = lo[kept]
        st.tile_inner_max[kept] = np.maximum(st.tile_inner_max[kept], hi[kept])
        recount |= fell
    if flip:
        recount |= model.coastal_tiles
    if max(st.inner_reach, st.outer_reach) > REBASE_CELLS * g.h:
        _rebase(model, st)
        recount = model.n_outer > 0
    _recount(model, st, recount)
    st.t = float(t)
    return st


def _rebase(model: ObserverModel, state: ObserverState) -> None:
    """Store both fields against zero reach again (the band must not depend on the
    mission's length: float32 against a reach of 1e7 cells keeps no sub-cell digit)."""
    ti, tj = _tiles(model.n_outer > 0)
    K.rebase(state.inner_field, state.outer_field, state.inner_reach, state.outer_reach, ti, tj)
    # block minima may only be low: E moved down by R, so start them from zero (blocks
    # with no cell in O stay +inf: their cells never change), then count them again
    state.block_min[state.block_min != K.INF32] = 0.0
    state.inner_reach = 0.0
    state.outer_reach = 0.0
    state.tile_gap = None
    state.outer_deep = None  # (F moved by R, rounded: the deep test must be made again)


def secure_masks(model: ObserverModel, state: ObserverState) -> tuple[np.ndarray, np.ndarray]:
    """``(inner, outer)``: guaranteed secure cells of O, and cells of O that may hold
    truly secure points (the inner and outer approximations of S)."""
    inner = lazy_zeros(model.grid.shape, np.bool_)
    outer = lazy_zeros(model.grid.shape, np.bool_)
    K.masks(
        state.inner_field,
        state.outer_field,
        model.clamp_level,
        state.left_x,
        state.inner_reach,
        state.outer_reach,
        model.xin_threshold,
        state.outer_step_last,
        model.world.outer,
        inner,
        outer,
        model.grid.h,
        state.tile_inner_max,
        state.tile_cells_in_x,
        model.n_outer,
    )
    return inner, outer


def possible_packed(model: ObserverModel, state: ObserverState, out: np.ndarray | None = None) -> np.ndarray:
    """The possible set (cells of O not guaranteed secure, eq. 3's complement of the inner
    approximation), packed along rows: ``np.packbits(model.world.outer & ~inner, axis=1)``
    for ``inner = secure_masks(model, state)[0]``, bit for bit, in one pass over the grid
    (what the passes store for every sample). ``out``: a ``(ny, ceil(nx / 8))`` uint8
    array to write into (a pass reuses one: a fresh 8 MB a step at 8192² cells is paid in
    page faults)."""
    g = model.grid
    if out is None:
        out = np.empty((g.ny, (g.nx + 7) // 8), np.uint8)
    K.possible_bits(state.inner_field, state.inner_reach, model.world.outer, model.outer_bits,
                    state.tile_inner_min, state.tile_inner_max, model.n_outer, out)
    return out


def secure_inner(model: ObserverModel, state: ObserverState) -> np.ndarray:
    """Guaranteed secure cells (the inner approximation of S), as a bool grid."""
    return secure_masks(model, state)[0]


def secure_outer(model: ObserverModel, state: ObserverState) -> np.ndarray:
    """Cells that may hold truly secure points (the outer approximation of S)."""
    return secure_masks(model, state)[1]


class Observer:
    """Thin stateful runner around :func:`init` and :func:`step`.

    Parameters
    ----------
    world
        The world rasterized on the grid (:func:`securezone.world.grid.rasterize`).
    settings
        :class:`ObserverSettings`.

    Examples
    --------
    >>> obs = Observer(rasterize(grid, sea), ObserverSettings(detection_range=500, intruder_speed=1))
    >>> obs.start(0.0, positions0)
    >>> obs.update(10.0, positions1)
    >>> obs.secure_area()
    """

    def __init__(self, world: WorldRaster, settings: ObserverSettings):
        self.model = ObserverModel.build(world, settings)
        self.state: ObserverState | None = None

    @property
    def grid(self) -> Grid:
        return self.model.grid

    def start(self, t0: float, positions, footprints=None, *, errors=None) -> ObserverState:
        self.state = init(self.model, t0, positions, footprints, errors=errors)
        return self.state

    def update(self, t: float, positions, footprints=None, *, errors=None) -> ObserverState:
        if self.state is None:
            return self.start(t, positions, footprints, errors=errors)
        self.state = step(self.model, self.state, t, positions, footprints, inplace=True, errors=errors)
        return self.state

    def _need(self) -> ObserverState:
        if self.state is None:
            raise RuntimeError("call start() first")
        return self.state

    def secure_inner(self) -> np.ndarray:
        return secure_inner(self.model, self._need())

    def secure_outer(self) -> np.ndarray:
        return secure_outer(self.model, self._need())

    def possible(self) -> np.ndarray:
        """Cells that may hold an undetected intruder (outer approximation of X)."""
        return self.model.world.outer & ~self.secure_inner()

    def secure_area(self) -> float:
        """Area (m²) of O covered by the guaranteed secure cells."""
        return float(self._need().tile_area_inner.sum() * self.grid.cell_area)

    def secure_area_outer(self) -> float:
        """Area (m²) of O covered by the outer approximation of S."""
        return float(self._need().tile_area_outer.sum() * self.grid.cell_area)
