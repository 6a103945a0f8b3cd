r"""Geodesic fronts: chains of robots on the level sets of a distance through the sea.

The paper's conclusion asks for a strategy "based on the shape of the secure zone and
also on the shape of the boundary of O" that works where the barrier of section 4.3
does not (islands, archipelagos). This one sweeps any sea O:

Distance through the sea
    ``D(x)``, the length of the shortest path inside O from the start set (the world's
    mouth line, and seeds) to ``x``, computed by Dijkstra on a 16-neighbour graph of the
    raster's sea cells (cells wholly inside O; a knight move costs ``sqrt(5) h``; the
    metric error of the 16-neighbour stencil is below 3 %). Islands are holes of the
    graph, so ``D`` goes around them.
Fronts
    At time ``t`` the swept region is ``{D <= r0 + v t}`` (``v``: ``advance_speed``,
    ``r0``: the disk the robots cover where they are deployed) and the fronts are the
    level set ``{D = r0 + v t}``: curves whose ends lie on coasts, one per connected
    component. At an island a front splits into branches that rejoin behind it; in a
    closed sea (the paper's setting, eq. 2 with no entry through the boundary of O)
    the region behind a closed chain stays free of intruders, so the fronts only have
    to stay closed, not to outrun ``vbar``.
Chains (section 2.3: constant spacing along a moving curve)
    The robots of a front sit at equal arc length along it, ends included (the end
    robots are half a spacing from the coast), so the chain's largest gap is
    ``(L + 2 e) / m`` for a front of length ``L`` with ``m`` robots, where ``e`` (1.5
    cells) is how far the raster's contour may stop short of the coast. A chain is
    closed on the raster when two neighbours ``c`` apart overlap on a waist of at least
    ``w`` (``waist_cells``): ``c <= 2 sqrt(d_eff^2 - w^2/4)`` with
    ``d_eff = d - sqrt(2) h`` (the observer is sure of a cell only when its farthest
    corner is in the disk); between two samples a front and an intruder close in by
    ``(v + vbar) dt``, which must be less than the waist minus two cells.
Splits, merges and reassignment
    Fronts are tracked from knot to knot (every ``knot_dt``): the components of the new
    level set are matched to the old ones by proximity; the robots of a group of old
    components are shared among their new components in proportion to what each will
    need (the largest number of robots its descendants need before they merge with
    another lineage, computed backwards over the whole plan), at least one each, and
    placed on their arc-length slots by the assignment that moves the robots the least
    (:func:`scipy.optimize.linear_sum_assignment` on squared distances). Robots are
    conserved: a group hands all its robots to its children. A robot whose front has
    vanished (the pocket behind it is swept) holds its position.
Several fronts (pincer)
    Seeds are extra start points: each grows a front from a small circle. ``seeds:
    auto`` picks them greedily at the open-water point farthest (through the sea)
    from the start set so far (a pincer against the mouth's front, then more) and
    keeps the number of seeds that ends the sweep soonest with the robots available.
    Robots are given to the fronts at the start in proportion to their needs.
Where the robots are
    Every reference point is on a contour between centres of cells wholly inside O,
    so it is in the sea; the spline between knots and the tracking error of eq. (1)
    keep the robots within a few hundred metres of it.

The planner (:meth:`FrontsStrategy.reset`) refuses a plan whose chains would open
(:class:`~securezone.errors.InputError` naming the fix: more robots, or a shorter
sample period).

Why one module of over 600 lines: the distance through the sea, the level-set fronts,
their splits and merges and the time law are one plan; the chains' own helpers (slots,
recycling, sea paths, opened sea) are in :mod:`.chains`. Experimental (docs/strategies.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import binary_dilation, distance_transform_edt, find_objects, label
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from ...errors import InputError, warn_input
from ...world.grid import Grid, rasterize
from ...world.sea import World
from ..control.tracking import Reference
from .base import MissionContext, SecureZoneView, Strategy
from .chains import (
    LinearPath,
    SeaPaths,
    SeaSnap,
    advance_along,
    chain_gaps,
    chain_slots,
    narrows,
    open_sea,
    robot_sea,
    simultaneous_peaks,
    smooth_polyline,
)
from .cleaners import CleanerSquad, leak_labels, plan_index, sea_route
from .lookouts import LookoutSquad, Visit, merge_visits

__all__ = [
    "FrontsParams",
    "FrontsPlan",
    "FrontsStrategy",
    "arc_slots",
    "chain_arithmetic",
    "level_components",
    "sea_distance",
]

Array = np.ndarray

#: The 16-neighbour stencil (half of it; the graph is symmetric): steps and the cells a
#: step passes through besides its ends (all must be sea: no cutting corners of land).
_STEPS: tuple[tuple[int, int, tuple[tuple[int, int], ...]], ...] = (
    (0, 1, ()),
    (1, 0, ()),
    (1, 1, ((0, 1), (1, 0))),
    (1, -1, ((0, -1), (1, 0))),
    (1, 2, ((0, 1), (1, 1))),
    (2, 1, ((1, 0), (1, 1))),
    (2, -1, ((1, 0), (1, -1))),
    (1, -2, ((0, -1), (1, -1))),
)


@dataclass(frozen=True)
class FrontsParams:
    """Parameters of the geodesic-fronts sweep.

    Attributes
    ----------
    reference_speed
        Largest speed of a reference point (m/s); the mission sets it to 0.85 times the
        robots' top speed when not given.
    advance_speed
        Normal speed of the fronts ``v`` (m/s); ``None``: ``advance_fraction`` times
        ``reference_speed``, capped by the sampling condition ``(v + vbar) dt < waist``.
    advance_fraction
        See ``advance_speed``: the rest of ``reference_speed`` is left to the robots'
        sliding along their fronts (where a front grows, shrinks or splits).
    spacing
        Largest gap allowed between neighbours of a chain (m); ``None``: from the
        mission's arithmetic (:func:`chain_arithmetic`).
    from_mouth
        Start a front on the world's mouth line (when it has one).
    seeds
        ``"auto"``, or a list of ``[x, y]`` start points in the world's input frame.
    far_coast
        A second start set for a pincer: the mainland coast whose distance from the
        other start sets is at least this fraction of the largest distance (a front
        leaves that coast and meets the mouth's front); ``"auto"``: the planner tries
        0.5 to 0.8 besides point seeds; ``None``: no coast start.
    seed_speed_fraction
        The seeds' fronts advance at this fraction of ``advance_speed`` (a circle
        growing from a seed lengthens as it goes: a slower one needs fewer robots and
        meets the mouth's front farther in); ``"auto"``: the planner tries 1 and 0.6
        and keeps the fastest plan the robots can hold.
    max_seeds
        Largest number of automatic seeds tried.
    deploy_radius
        ``r0``: the fronts start at ``D = r0`` (m; ``None``: half the sure radius; at
        least a planning cell), the robots' disks covering what lies behind.
    plan_cell
        Cell of the planning raster (m); ``None``: the mission's cell.
    knot_dt
        Time between plan knots (s).
    fill_islets_cells
        Islands of at most this many cells are filled in the planning raster (a front
        would split around each; a robot over one is less than a cell from the sea).
    end_cells
        How far (planning cells) a contour may stop short of the coast (it ends between
        the centres of the last cells that touch O): the end robots are placed so that
        their disks reach that far, plus ``opening_m`` (a front on the opened sea ends
        that far short of the coast in a cove).
    pocket_fraction
        A front that vanishes within this fraction of ``d_eff`` of advance (a small
        pocket: a cove, a short inlet) gets no robot of its own; the chain passing its
        entrance sees it.
    max_wait
        The fronts slow down where a reference point would fall behind its slot by more
        than its chain's slack (an end sliding along a coast at a grazing angle), down
        to ``1 / max_wait`` of their speed; beyond that the point lags and catches up.
    lag_cells
        The slack is at most this many planning cells (a lagging point goes straight
        to its slot and may cut a corner of land).
    loiter_radius, loiter_speed
        Circle (m) and speed (m/s) of a robot that holds (its front has vanished).
    spline
        ``"pchip"`` (shape-preserving cubic, the default: no overshoot onto land; its
        slope may reach three times a step's mean speed where the fronts pause),
        ``"linear"`` (piecewise linear in time: never faster than the step allows, but
        the velocity jumps at the knots and a robot whose reference reverses can lose
        it: measured on the bay, a robot 177 km from its point, against 5.5 km with
        PCHIP) or ``"cubic"`` (clamped cubic: smooth velocities, may overshoot between
        unevenly spaced knots).
    smooth_m
        The chains' slots are at equal arc length along the front smoothed over this
        window (m; ``None``: half the spacing; 0: the raw contour). The raw level set has
        a tongue in every cove it passes, and equal arc length on it shifts the whole
        chain at each cove (:func:`securezone.fleet.strategies.chains.smooth_slots`).
    recycle
        Robots whose front vanished (a swept pocket) travel through the sea to the
        nearest front and join its chain (:class:`~securezone.fleet.strategies.chains.SeaPaths`),
        and a lineage is given the largest number of robots its fronts need at the same
        time (:func:`~securezone.fleet.strategies.chains.simultaneous_peaks`); ``False``: they
        hold and every descendant's peak is counted.
    opening_m
        The fronts are planned on the sea opened by a disk of this radius (m; ``None``:
        a quarter of the spacing; 0: the whole sea): coves, inlets and straits narrower
        than twice it are left out (:func:`~securezone.fleet.strategies.chains.open_sea`). A
        left-out part within ``0.8 d_eff`` of the planned sea is seen by the chains
        passing it; a deeper one (an estuary, a lagoon) is closed off by a sentinel at
        its entrance and stays unproven (:func:`~securezone.fleet.strategies.chains.narrows`).
    max_sentinels
        At most this many sentinels; ``None`` (the default): every robot the fronts do
        not need. An inlet that neither the chains see nor a sentinel closes off leaks
        (measured: the Viveiro ria behind the mouth's front after 7 h with 12): the
        plan reports them (``unguarded_inlets``) and warns.
    respace_budget
        Largest speed (m/s) of a slot along its front toward the equal spacing
        (:func:`~securezone.fleet.strategies.chains.chain_slots`); ``None``: none (the robots
        move toward the equal spacing at ``reference_speed``, lagging behind the front
        while their chain stays closed).
    cleaners
        Robots kept back from the chains that read the secure zone at each sample and
        look into what leaked behind the fronts (:mod:`~securezone.fleet.strategies.cleaners`;
        the observer then runs during the mission). With line-of-sight footprints a
        chain cannot see behind every headland it passes.
    cleaner_lag_s
        A cleaner with no leak to look into waits near the end of a front where it was
        this long ago (s).
    lookouts
        Robots kept back from the chains and sent, on a schedule fixed before the
        mission, where a rehearsal of the plan through the observer shows leaks
        (:mod:`~securezone.fleet.strategies.lookouts`); they need nothing during the
        mission.
    rehearsals
        Rounds of rehearsal (each runs the observer over the plan once and adds
        visits for the leaks it shows).
    """

    reference_speed: float | None = None
    advance_speed: float | None = None
    advance_fraction: float = 0.9
    spacing: float | None = None
    from_mouth: bool = True
    seeds: str | tuple[tuple[float, float], ...] = "auto"
    max_seeds: int = 2
    far_coast: float | None = None
    seed_speed_fraction: str | float = "auto"
    deploy_radius: float | None = None
    plan_cell: float | None = None
    knot_dt: float = 300.0
    fill_islets_cells: int = 4
    end_cells: float = 1.0
    pocket_fraction: float = 0.5
    max_wait: float = 1000.0
    lag_cells: float = 2.0
    loiter_radius: float = 200.0
    spline: str = "pchip"
    loiter_speed: float = 0.3
    smooth_m: float | None = None
    recycle: bool = True
    opening_m: float | None = None
    max_sentinels: int | None = None
    respace_budget: float | None = None
    cleaners: int = 0
    cleaner_lag_s: float = 1800.0
    lookouts: int = 0
    rehearsals: int = 3

    def __post_init__(self) -> None:
        checks = {
            "reference_speed": self.reference_speed is None or self.reference_speed > 0,
            "advance_speed": self.advance_speed is None or self.advance_speed > 0,
            "advance_fraction": 0 < self.advance_fraction <= 1,
            "spacing": self.spacing is None or self.spacing > 0,
            "max_seeds": 0 <= self.max_seeds <= 12,
            "deploy_radius": self.deploy_radius is None or self.deploy_radius >= 0,
            "plan_cell": self.plan_cell is None or self.plan_cell > 0,
            "knot_dt": self.knot_dt > 0,
            "fill_islets_cells": self.fill_islets_cells >= 0,
            "end_cells": self.end_cells >= 0,
            "pocket_fraction": self.pocket_fraction >= 0,
            "max_wait": self.max_wait >= 1,
            "lag_cells": self.lag_cells >= 0,
            "loiter_radius": self.loiter_radius > 0,
            "loiter_speed": self.loiter_speed > 0,
            "smooth_m": self.smooth_m is None or self.smooth_m >= 0,
            "opening_m": self.opening_m is None or self.opening_m >= 0,
            "max_sentinels": self.max_sentinels is None or self.max_sentinels >= 0,
            "cleaners": self.cleaners >= 0,
            "cleaner_lag_s": self.cleaner_lag_s >= 0,
            "lookouts": self.lookouts >= 0,
            "rehearsals": self.rehearsals >= 1,
        }
        for key, ok in checks.items():
            if not ok:
                raise InputError(f"fronts parameter {key} = {getattr(self, key)!r} is out of range")
        if self.far_coast is not None and not 0 < self.far_coast < 1:
            raise InputError(f"fronts parameter far_coast = {self.far_coast!r}: give a fraction "
                             "between 0 and 1, or null")
        f = self.seed_speed_fraction
        if (isinstance(f, str) and f != "auto") or (not isinstance(f, str) and not 0 < f <= 1):
            raise InputError(f"fronts parameter seed_speed_fraction = {f!r}: give 'auto' or a "
                             "fraction in (0, 1]")
        if isinstance(self.seeds, str) and self.seeds != "auto":
            raise InputError(f"fronts parameter seeds = {self.seeds!r}: give 'auto' or a list of [x, y]")

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any]) -> FrontsParams:
        """Parameters from a scenario's ``strategy:`` mapping (unknown keys refused)."""
        known = set(cls.__dataclass_fields__)
        bad = sorted(set(params) - known)
        if bad:
            raise InputError(f"unknown parameter {bad[0]!r} for strategy 'fronts' "
                             f"(known: {', '.join(sorted(known))})")
        kw: dict[str, Any] = {}
        for key, value in params.items():
            if key == "seeds" and not isinstance(value, str):
                try:
                    kw[key] = tuple((float(p[0]), float(p[1])) for p in value)
                    if any(len(p) != 2 for p in value):
                        raise ValueError
                except (TypeError, ValueError, IndexError):
                    raise InputError("seeds must be 'auto' or a list of [x, y] points") from None
            elif key == "spline":
                if value not in ("linear", "pchip", "cubic"):
                    raise InputError(f"spline must be 'linear', 'pchip' or 'cubic', got {value!r}")
                kw[key] = value
            elif key in ("seeds", "seed_speed_fraction") and isinstance(value, str):
                kw[key] = value
            elif key in ("from_mouth", "recycle"):
                if not isinstance(value, bool):
                    raise InputError(f"{key} must be true or false, got {value!r}")
                kw[key] = value
            elif key in ("max_seeds", "fill_islets_cells", "max_sentinels", "cleaners", "lookouts",
                         "rehearsals"):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise InputError(f"{key} must be a whole number, got {value!r}")
                kw[key] = value
            elif value is None:
                kw[key] = None
            else:
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise InputError(f"{key} must be a number, got {value!r}")
                kw[key] = float(value)
        return cls(**kw)


def chain_arithmetic(ctx: MissionContext) -> dict[str, float]:
    """What a closed chain needs on the mission's raster.

    Returns
    -------
    dict
        ``d_eff = (d - E) scale_min - sqrt(2) h`` (m), the radius the inner observer is
        sure to clear; ``waist = waist_cells h`` (m); ``max_spacing = 2 sqrt(d_eff^2 -
        waist^2 / 4)`` (m); ``max_advance_speed = (waist - 2 h) / dt - vbar`` (m/s);
        ``max_dt_s``, the longest sample period for a front at ``reference_speed``.
    """
    h = ctx.cell_m
    d_eff = (ctx.range_m - ctx.position_error_m) * ctx.scale_min - math.sqrt(2.0) * h
    waist = ctx.waist_cells * h
    if d_eff <= 0.5 * waist:
        raise InputError(
            f"with cells of {h:g} m a detection range of {ctx.range_m:g} m leaves a sure radius of "
            f"{d_eff:.0f} m, too small for a {ctx.waist_cells:g}-cell waist: use smaller cells "
            "(cell_m) or fewer waist_cells"
        )
    return {
        "d_eff": d_eff,
        "waist": waist,
        "max_spacing": 2.0 * math.sqrt(d_eff**2 - 0.25 * waist**2),
        "max_advance_speed": (waist - 2.0 * h) / ctx.dt_s - ctx.intruder_speed_mps,
    }


# ------------------------------------------------------------------ geometry on the raster
def _fill_islets(sea: Array, max_cells: int) -> Array:
    """``sea`` with land components of at most ``max_cells`` cells that touch no border filled."""
    if max_cells <= 0:
        return sea
    from scipy.ndimage import label

    lab, k = label(~sea)
    if k == 0:
        return sea
    size = np.bincount(lab.ravel())
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    small = size <= max_cells
    small[0] = False
    small[border] = False
    return sea | small[lab]


def _mainland_coast(sea: Array) -> Array:
    """Sea cells next to a large land mass (at least 5 % of the land cells) or the border."""
    from scipy.ndimage import binary_dilation, label

    lab, k = label(~sea)
    size = np.bincount(lab.ravel())
    size[0] = 0
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    big = size >= 0.05 * size.sum()
    big[border] = True
    big[0] = False
    return sea & binary_dilation(big[lab])


def sea_graph(sea: Array, h: float) -> tuple[Array, Array, Array, Array]:
    """Edges of the 16-neighbour graph of the sea cells (no cutting corners of land).

    Returns
    -------
    rows, cols, lengths, index
        One row per edge (node numbers, step length in metres) and the ``(ny, nx)`` node
        of each sea cell (``-1`` elsewhere).
    """
    ny, nx = sea.shape
    idx = -np.ones((ny, nx), np.int64)
    nn = int(sea.sum())
    idx[sea] = np.arange(nn)
    rows, cols, wts = [], [], []
    pad = np.zeros((ny + 4, nx + 4), bool)
    pad[2:-2, 2:-2] = sea
    for di, dj, via in _STEPS:
        ok = sea.copy()
        for vi, vj in ((di, dj), *via):
            ok &= pad[2 + vi: 2 + vi + ny, 2 + vj: 2 + vj + nx]
        i, j = np.nonzero(ok)
        rows.append(idx[i, j])
        cols.append(idx[i + di, j + dj])
        wts.append(np.full(len(i), h * math.hypot(di, dj)))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(wts), idx


def sea_distance(sea: Array, h: float, sources: Array, offsets: Array | None = None) -> Array:
    """Shortest-path length through the sea cells from the nearest source cell (m).

    Parameters
    ----------
    sea
        ``(ny, nx)`` boolean mask of the cells a path may use.
    h
        Cell side (m).
    sources
        ``(ny, nx)`` boolean mask of the start cells (distance ``offsets`` there).
    offsets
        ``(ny, nx)`` start distances on the source cells (default 0).

    Returns
    -------
    numpy.ndarray
        ``(ny, nx)`` distances, ``inf`` on land and where the sea is not reachable.
    """
    r, c, w, idx = sea_graph(sea, h)
    nn = int(sea.sum())
    # a virtual node nn joined to every source by its offset
    src = idx[sources & sea]
    off = np.zeros(len(src)) if offsets is None else offsets[sources & sea]
    r = np.concatenate([r, np.full(len(src), nn)])
    c = np.concatenate([c, src])
    w = np.concatenate([w, off + 1e-9])
    G = coo_matrix((np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                   shape=(nn + 1, nn + 1)).tocsr()
    dist = dijkstra(G, directed=False, indices=nn)
    out = np.full(sea.shape, np.inf)
    out[sea] = dist[:nn]
    return out


def contours(grid: Grid, D: Array):
    """A contourpy generator of ``D`` on the cell centres (NaN where ``D`` is infinite).

    Build it once for a field and pass it to :func:`level_components` for each level:
    building it (masking the grid) cost more than tracing a level (bay plan: 2,928
    generators, 44 s of its 297 s).
    """
    import contourpy

    xc, yc = grid.centers()
    z = np.where(np.isfinite(D), D, np.nan)
    return contourpy.contour_generator(x=xc, y=yc, z=z, line_type=contourpy.LineType.Separate)


def level_components(grid: Grid, D: Array, level: float, min_length: float = 0.0, *,
                     generator=None) -> list[tuple[Array, bool]]:
    """The level set ``{D = level}`` as polylines between cell centres where ``D`` is finite.

    Parameters
    ----------
    generator
        :func:`contours` of ``grid`` and ``D``, when several levels of one field are traced.

    Returns
    -------
    list of (points, closed)
        ``(K, 2)`` metric points of each component, and whether it is a closed loop
        (first point repeated at the end). Components shorter than ``min_length`` are
        left out.
    """
    gen = contours(grid, D) if generator is None else generator
    out = []
    for line in gen.lines(level):
        if len(line) < 2:
            continue
        L = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        if L < min_length:
            continue
        closed = bool(np.allclose(line[0], line[-1]))
        out.append((np.asarray(line, float), closed))
    return out


def _length(pts: Array) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def arc_slots(pts: Array, closed: bool, m: int, end_ext: float = 0.0) -> Array:
    """``m`` points at equal arc length along a polyline (section 2.3's constant spacing).

    On an open curve of length ``L`` extended by ``end_ext`` at both ends the spacing is
    ``(L + 2 end_ext) / m`` and the end points are half a spacing from the extended ends
    (clipped to the curve); on a closed curve the spacing is ``L / m``.
    """
    if m <= 0:
        return np.zeros((0, 2))
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    L = cum[-1]
    if closed:
        s = (np.arange(m) + 0.5) * L / m
    else:
        c = (L + 2.0 * end_ext) / m
        s = np.clip(-end_ext + (np.arange(m) + 0.5) * c, 0.0, L)
    return np.column_stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])])


def _gap(L: float, closed: bool, m: int, end_ext: float) -> float:
    """Largest gap of a chain of ``m`` robots on a front of length ``L``."""
    if m <= 0:
        return math.inf
    return (L if closed else L + 2.0 * end_ext) / m


# ------------------------------------------------------------------ the plan
@dataclass
class FrontsPlan:
    """A computed sweep.

    Attributes
    ----------
    knots
        ``(K,)`` times (s).
    points
        ``(K, n, 2)`` reference points of every robot at the knots.
    active
        ``(K, n)`` whether each robot is on a front at the knot.
    spline
        Shape-preserving piecewise cubic (PCHIP) of ``points`` in time.
    sweep_time
        When the last front vanishes, after ``t0`` (s).
    fronts
        ``(K,)`` number of fronts (components) at each knot.
    max_gap
        ``(K,)`` largest gap of any chain at each knot (m).
    tau
        ``(K,)`` nominal arrival time (the level of the arrival-time field) at each knot;
        the real time runs slower where the fronts wait for their robots.
    owner
        ``(K, n)`` the front (component index at that knot) each robot's slot is on;
        -1: free (holding or travelling to a front), -2: a sentinel.
    detours
        ``{k: {robot: polyline}}``: between knots ``k`` and ``k + 1`` these robots follow
        a path through the sea instead of the spline (their chord crosses land).
    info
        Numbers for ``summary.json``.
    """

    knots: Array
    points: Array
    active: Array
    spline: PchipInterpolator | CubicSpline
    sweep_time: float
    fronts: Array
    max_gap: Array
    info: dict[str, Any] = field(default_factory=dict)
    tau: Array | None = None
    owner: Array | None = None
    detours: dict[int, dict[int, Array]] = field(default_factory=dict)


@dataclass
class _Comp:
    pts: Array
    closed: bool
    length: float
    need: int
    parents: list[int] = field(default_factory=list)
    children: list[int] = field(default_factory=list)
    peak: float = 0.0


class FrontsStrategy(Strategy):
    """The geodesic-fronts sweep (see the module docstring).

    Parameters
    ----------
    params
        :class:`FrontsParams`.
    """

    name = "fronts"

    def __init__(self, params: FrontsParams | None = None):
        self.params = params or FrontsParams()
        self.context: MissionContext | None = None
        self.plan: FrontsPlan | None = None
        self.world: World | None = None
        self._arith: dict[str, float] | None = None
        self._seeds_m: Array = np.zeros((0, 2))
        self._sentinels: Array = np.zeros((0, 2))
        self._info: dict[str, Any] = {}
        self.squad: CleanerSquad | None = None
        self.lookout_squad: LookoutSquad | None = None
        self._paths_memo: SeaPaths | None = None
        # cleaners read the secure zone (the observer runs online)
        self.needs_secure_zone = self.params.cleaners > 0

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> FrontsStrategy:
        """The strategy from a scenario's ``strategy:`` mapping."""
        return cls(FrontsParams.from_mapping(params))

    def configure(self, context: MissionContext) -> None:
        """Take the mission's sensor, raster, sampling and robots (for the arithmetic)."""
        self.context = context

    # ------------------------------------------------------------------ planning
    def _settings(self) -> tuple[float, float, float, float, float]:
        """``(cell, spacing, advance speed, deploy radius, reference speed)``."""
        p = self.params
        ctx = self.context
        if ctx is None:
            raise InputError("the fronts strategy needs the mission's context: call configure() first")
        ar = chain_arithmetic(ctx)
        self._arith = ar
        cell = p.plan_cell or ctx.cell_m
        spacing = p.spacing or ar["max_spacing"]
        vref = p.reference_speed or 0.85 * ctx.speed_max_mps
        if vref >= ctx.speed_max_mps:
            raise InputError(
                f"strategy.reference_speed ({vref:g} m/s) must be below the robots' speed_max_mps "
                f"({ctx.speed_max_mps:g}): the controller needs a margin"
            )
        if ar["max_advance_speed"] <= 0:
            dt_max = (ar["waist"] - 2 * ctx.cell_m) / max(ctx.intruder_speed_mps + 0.1, 1e-9)
            raise InputError(
                f"dt_s = {ctx.dt_s:g} s is too long: in one sample an intruder at "
                f"{ctx.intruder_speed_mps:g} m/s crosses the chain's {ar['waist']:.0f} m waist; "
                f"sample at least every {dt_max:.0f} s"
            )
        v = p.advance_speed or p.advance_fraction * vref
        if v >= ar["max_advance_speed"]:
            if p.advance_speed is not None:
                dt_max = (ar["waist"] - 2 * ctx.cell_m) / (v + ctx.intruder_speed_mps)
                raise InputError(
                    f"strategy.advance_speed {v:g} m/s: between two samples the front and an intruder "
                    f"close in by ({v:g} + {ctx.intruder_speed_mps:g}) x {ctx.dt_s:g} s, more than the "
                    f"waist; sample at least every {dt_max:.0f} s or advance slower"
                )
            v = 0.95 * ar["max_advance_speed"]
        r0 = p.deploy_radius if p.deploy_radius is not None else 0.5 * ar["d_eff"]
        # a front at D = 0 is the start set itself, which no level line traces
        r0 = max(r0, float(p.plan_cell or ctx.cell_m))
        self._vref = vref
        self._v = v
        return cell, spacing, v, r0, vref

    def reset(self, world: World, robots: int, *, t0: float = 0.0) -> Array:
        """Plan the sweep of ``world`` with ``robots`` robots; the initial states.

        Raises
        ------
        InputError
            When the chains would open: fewer robots than the fronts need (the message
            gives the number and the arithmetic), or a sample period too long.

        Long because the plan's choices (seeds, sentinels, counts per front) are
        made together, each from the previous one's result.
        """
        cell, spacing, v, r0, vref = self._settings()
        n_clean = self.params.cleaners
        n_look = self.params.lookouts
        if n_clean + n_look >= robots:
            raise InputError(f"strategy.cleaners + strategy.lookouts ({n_clean} + {n_look}) must be "
                             f"fewer than the robots ({robots})")
        robots -= n_clean + n_look  # the fronts and sentinels get the others
        if self.context.open_boundary and self.params.from_mouth and world.mouth is not None:
            raise InputError("open_boundary lets intruders in behind a front that leaves the mouth: "
                             "set strategy.from_mouth: false (fronts from seeds toward the mouth)")
        self.world = world
        grid = Grid.covering(world.bounds, cell)
        wr = rasterize(grid, world.geometry)
        # every cell that touches O: the observer may hold intruders in any of them, so an
        # inlet the plan did not reach would leak; a cell centre is within 0.71 cell of O
        sea = _fill_islets(wr.outer, self.params.fill_islets_cells)
        mouth_src = np.zeros_like(sea)
        if self.params.from_mouth and world.mouth is not None:
            xc, yc = grid.centers()
            X, Y = np.meshgrid(xc, yc)
            dm = shapely.distance(world.mouth, shapely.points(X.ravel(), Y.ravel())).reshape(sea.shape)
            mouth_src = sea & (dm <= 1.5 * cell)
        seeds = self._explicit_seeds(world, grid, sea)
        # the fronts are planned on the opened sea (no tongue up every inlet); what it
        # leaves out is seen by the chains passing it, or closed off by sentinels
        full_sea = sea
        opening = 0.25 * spacing if self.params.opening_m is None else float(self.params.opening_m)
        sea = open_sea(full_sea, grid.h, opening)
        mouth_full = mouth_src.copy()
        mouth_src &= sea
        if seeds is not None and len(seeds):
            seeds = self._snap_seeds(grid, sea, seeds)
        if seeds is not None and not len(seeds) and not mouth_src.any():
            raise InputError(f"world {world.name!r} has no mouth line and the fronts have no seeds: "
                             "give strategy.seeds (points in the sea) or seeds: auto")
        # a front ends on the opened sea's edge, up to `opening` short of the coast in a
        # cove: its end robots sit that much closer to its ends, so their disks reach it
        end_ext = self.params.end_cells * cell + opening
        fc = self.params.far_coast
        ff = self.params.seed_speed_fraction
        fs = [1.0, 0.6] if ff == "auto" else [float(ff)]
        tries: list[tuple[Array, float, float | None]] = []
        if seeds is not None:
            tries += [(seeds, f, fc) for f in (fs if len(seeds) else [1.0])]
        else:
            cand = self._auto_seeds(grid, sea, mouth_src, r0, self.params.max_seeds, spacing)
            first = 0 if mouth_src.any() else 1
            for k in range(first, len(cand) + 1):
                tries += [(cand[:k], f, fc) for f in (fs if (k and mouth_src.any()) else [1.0])]
        ok: list = []
        fails = []
        for sd, f, q in tries:
            T = self._arrival(grid, sea, mouth_src, sd, r0, v, f, q)
            comps, knots = self._trace(grid, T, spacing, end_ext, coarse=len(tries) > 1)
            need = self._needs(comps)
            Tend = float(knots[-1])
            fails.append((need, Tend, len(sd), f, q))
            if need <= robots:
                ok.append((Tend, len(fails) - 1, (sd, Tend, f, q)))
        # the coarse trace only ranks the plans: the fastest whose full trace fits wins
        best = None
        for _, _, cand_ in sorted(ok, key=lambda z: (z[0], z[1])):
            T = self._arrival(grid, sea, mouth_src, cand_[0], r0, v, cand_[2], cand_[3])
            if len(tries) == 1 or self._needs(self._trace(grid, T, spacing, end_ext)[0]) <= robots:
                best = cand_
                break
        if best is None:
            need = min(x[0] for x in fails)
            raise InputError(
                f"the fronts need at least {need} robots to stay closed (longest chains / "
                f"{spacing / 1e3:.2f} km spacing = 2 sqrt(d_eff² - waist²/4) with d_eff = "
                f"{self._arith['d_eff'] / 1e3:.2f} km), got {robots}: use at least {need} robots, "
                "a longer range or smaller cells"
            )
        seeds, _, f_best, q_best = best
        T = self._arrival(grid, sea, mouth_src, seeds, r0, v, f_best, q_best)
        if opening > 0:
            T = self._reach_through_narrows(grid, full_sea, T, mouth_full, seeds, r0, v, f_best, q_best,
                                            4.0 * spacing**2)
        # a left-out cell is seen by an end robot passing it when it lies within what the
        # end disk reaches beyond the front's end: d_eff - (spacing / 2 - end_ext), less a cell
        reach = max(0.0, self._arith["d_eff"] - (0.5 * spacing - end_ext) - cell)
        need = self._needs(self._trace(grid, T, spacing, end_ext)[0])
        cap = self.params.max_sentinels
        cap = max(0, robots - need) if cap is None else cap
        sentinels, guarded, seen = narrows(full_sea, np.isfinite(T), grid, reach, 0.5 * spacing, cap)
        swept_any = np.isfinite(T) | guarded | seen
        unguarded = full_sea & ~swept_any
        lab, n_unguarded = label(unguarded, structure=np.ones((3, 3), bool))
        if n_unguarded:
            # only the parts deeper than the chains reach leak (the rest is seen in passing)
            far = distance_transform_edt(~np.isfinite(T)) * grid.h
            deep_parts = np.unique(lab[unguarded & (far > reach)])
            n_unguarded = int(len(deep_parts[deep_parts > 0]))
            unguarded &= np.isin(lab, deep_parts[deep_parts > 0])
        if n_unguarded:
            warn_input(
                f"the fronts leave {n_unguarded} inlet(s) ({unguarded.sum() * grid.h**2 / 1e6:.0f} km²) "
                f"neither seen by the chains nor closed off by a sentinel ({len(sentinels)} of at most "
                f"{cap}): intruders there leak behind the fronts; give strategy.max_sentinels "
                f"or more robots (the fronts need {need})")
        if need + len(sentinels) > robots:
            raise InputError(
                f"the fronts need at least {need} robots to stay closed and {len(sentinels)} sentinels "
                f"close off the inlets they leave out, got {robots}: use at least "
                f"{need + len(sentinels)} robots, a longer range or smaller cells")
        self._sentinels = sentinels
        # what the cleaners leave alone: inlets closed off or left out (never swept)
        self._excluded = binary_dilation(guarded | unguarded, iterations=1)
        self._grid, self._T, self._sea = grid, T, full_sea
        self._contours = None  # front_points' contour generator of this T (built on first use)
        self._plan_sea = sea
        # cells the robots may be over: the opened sea and what the fronts reach through narrows
        self._sea_swept = full_sea & np.isfinite(T)
        self._paths_memo = None  # the sea graph of this plan (built on first use)
        # ...and where reference points go: cell centres in O, a quarter cell from its
        # coast (a centre of a cell that only touches O may be 0.71 cell over land)
        deep = robot_sea(grid, wr.inner, wr.outer, world.geometry, 0.25 * grid.h)
        self._robot_sea = deep & (sea | self._sea_swept)
        self._snap = (SeaSnap(grid, self._robot_sea, into_cell=True) if self._robot_sea.any()
                      else SeaSnap(grid, sea | self._sea_swept))
        # a holding robot circles within the sea: its radius is capped by the distance
        # from its point to the nearest cell off that sea
        self._room = distance_transform_edt(self._robot_sea) * grid.h
        sentinels = self._snap(sentinels) if len(sentinels) else sentinels
        self._smooth = 0.5 * spacing if self.params.smooth_m is None else float(self.params.smooth_m)
        self._seeds_m = seeds
        self.plan = self._build(grid, T, spacing, end_ext, robots, vref, float(t0))
        self.plan.info.update({
            "fronts_robots_needed": int(self._needs_cache),
            "seeds_m": [[float(a), float(b)] for a, b in seeds],
            "seed_speed_fraction_used": f_best,
            "far_coast_used": q_best,
            "start_choices": [{"seeds": k, "seed_speed_fraction": f, "far_coast": q,
                               "robots_needed": int(nd), "sweep_time_s": Te}
                              for nd, Te, k, f, q in fails],
            "advance_speed_mps": v,
            "spacing_max_m": spacing,
            "deploy_radius_m": r0,
            "plan_cell_m": cell,
            "from_mouth": bool(mouth_src.any()),
            "opening_m": opening,
            "end_extension_m": end_ext,
            "seen_reach_m": reach,
            "sentinels": len(sentinels),
            "unguarded_inlets": n_unguarded,
            "unguarded_inlets_km2": float(unguarded.sum() * grid.h**2 / 1e6),
            "sentinels_m": [[float(a), float(b)] for a, b in sentinels],
            "guarded_fraction": float(guarded.sum() / max(1, int(full_sea.sum()))),
            "seen_fraction": float(seen.sum() / max(1, int(full_sea.sum()))),
            **{f"arithmetic_{k}": float(x) for k, x in self._arith.items()},
        })
        self.squad = None
        ref = self.references(t0, np.zeros((robots, 4)))
        x0 = np.column_stack([ref.w, np.arctan2(ref.dw[:, 1], ref.dw[:, 0]),
                              np.maximum(np.linalg.norm(ref.dw, axis=1), 0.05)])
        if n_clean or n_look:  # cleaners and lookouts start at the first fronts' ends, in turn
            ends = [p[[0, -1]] for p in self.front_points(t0) if not np.allclose(p[0], p[-1])]
            ends = np.vstack(ends) if ends else x0[:, :2]
        if n_clean:
            start = self._snap(ends[np.arange(n_clean) % len(ends)])
            self.squad = CleanerSquad(self, start, vref, lag_s=self.params.cleaner_lag_s)
            self.plan.info["cleaners"] = n_clean
            x0 = np.vstack([x0, np.column_stack([start, np.zeros(n_clean), np.full(n_clean, 0.05)])])
        self.lookout_squad = None
        if n_look:
            start = self._snap(ends[(n_clean + np.arange(n_look)) % len(ends)])
            self.lookout_squad = LookoutSquad(start, vref)
            self.plan.info["lookouts"] = n_look
            x0 = np.vstack([x0, np.column_stack([start, np.zeros(n_look), np.full(n_look, 0.05)])])
        return x0

    def _reach_through_narrows(self, grid, full_sea, T, mouth_src, seeds, r0, v, f, q, big_m2) -> Array:
        """Arrival times through narrow passages into large parts the opened sea cuts off.

        A part of the sea that the opened sea does not reach (a basin behind a strait
        narrower than twice the opening) and larger than ``big_m2`` is swept, not closed
        off: there the arrival times are those through the whole sea.
        """
        from scipy.ndimage import label

        rest = full_sea & ~np.isfinite(T)
        if not rest.any():
            return T
        lab, k = label(rest, structure=np.ones((3, 3), bool))
        size = np.bincount(lab.ravel(), minlength=k + 1) * grid.h**2
        big = np.flatnonzero(size[1:] > big_m2) + 1
        if not len(big):
            return T
        T_full = self._arrival(grid, full_sea, mouth_src, seeds, r0, v, f, q)
        sel = np.isin(lab, big) & np.isfinite(T_full)
        out = T.copy()
        out[sel] = T_full[sel]
        return out

    @staticmethod
    def _snap_seeds(grid: Grid, sea: Array, seeds: Array) -> Array:
        """Seeds moved to the nearest cell of the (opened) planning sea."""
        from scipy.ndimage import distance_transform_edt

        _, ind = distance_transform_edt(~sea, return_indices=True)
        xc, yc = grid.centers()
        i, j = grid.cell_of(seeds[:, 0], seeds[:, 1])
        i = np.clip(i, 0, grid.ny - 1)
        j = np.clip(j, 0, grid.nx - 1)
        return np.column_stack([xc[ind[1][i, j]], yc[ind[0][i, j]]])

    def _explicit_seeds(self, world: World, grid: Grid, sea: Array) -> Array | None:
        p = self.params
        if isinstance(p.seeds, str):
            return None
        if not p.seeds:
            return np.zeros((0, 2))
        sx, sy = world.frame.to_metric(np.array([q[0] for q in p.seeds], float),
                                       np.array([q[1] for q in p.seeds], float))
        pts = np.column_stack([sx, sy])
        for k, q in enumerate(pts):
            i, j = grid.cell_of(q[0], q[1])
            if not (0 <= i < grid.ny and 0 <= j < grid.nx and sea[i, j]):
                raise InputError(f"strategy.seeds[{k}] {list(p.seeds[k])} is not in the sea "
                                 f"(on the {grid.h:g} m planning raster)")
        return pts

    def _arrival(self, grid, sea, mouth_src, seeds, r0, v, f, far_coast) -> Array:
        """Time the fronts reach each cell: ``min_s (D_s - r0) / v_s`` over the start sets."""
        src = mouth_src.copy()
        if far_coast is not None and src.any():
            D = sea_distance(sea, grid.h, src)
            src = src | (_mainland_coast(sea) & np.isfinite(D)
                         & (D >= far_coast * float(np.max(D[np.isfinite(D)]))))
        T = np.full(sea.shape, np.inf)
        if src.any():
            T = (sea_distance(sea, grid.h, src) - r0) / v
        if len(seeds):
            ss = np.zeros_like(sea)
            for q in seeds:
                i, j = grid.cell_of(q[0], q[1])
                ss[int(i), int(j)] = True
            T = np.minimum(T, (sea_distance(sea, grid.h, ss) - r0) / (f * v))
        return T

    def _auto_seeds(self, grid, sea, mouth_src, r0, kmax, spacing) -> Array:
        """Greedy farthest-point seeds in open water (k-centre through the sea)."""
        from scipy.ndimage import distance_transform_edt

        if kmax == 0 and mouth_src.any():
            return np.zeros((0, 2))
        open_water = distance_transform_edt(sea) * grid.h >= min(0.5 * spacing, 4 * grid.h)
        if not open_water.any():
            open_water = sea
        xc, yc = grid.centers()
        seeds: list[Array] = []
        src = mouth_src.copy()
        if not src.any():
            # a closed sea: the first seed is the open-water cell farthest from every coast
            edt = distance_transform_edt(sea)
            i, j = np.unravel_index(int(np.argmax(edt)), sea.shape)
            seeds.append(np.array([xc[j], yc[i]]))
            src[i, j] = True
        while len(seeds) < max(kmax, 1):
            D = sea_distance(sea, grid.h, src)
            Dm = np.where(open_water & np.isfinite(D), D, -1.0)
            i, j = np.unravel_index(int(np.argmax(Dm)), sea.shape)
            if Dm[i, j] <= 2 * r0 + spacing:
                break
            seeds.append(np.array([xc[j], yc[i]]))
            src[i, j] = True
        return np.array(seeds).reshape(-1, 2)

    def _trace(self, grid, Tf, spacing, end_ext, coarse=False):
        """Components of the level sets ``{Tf = t}`` over the sweep, with parents and needs."""
        T = max(float(np.max(Tf[np.isfinite(Tf)])), self.params.knot_dt)
        dtk = self.params.knot_dt * (6 if coarse else 1)
        K = int(math.ceil(T / dtk)) + 1
        knots = np.linspace(0.0, T, K)
        comps: list[list[_Comp]] = []
        minlen = 0.5 * grid.h
        gen = contours(grid, Tf)
        for t in knots:
            cs = []
            for pts, closed in level_components(grid, Tf, t, minlen, generator=gen):
                L = _length(pts)
                need = max(1, int(math.ceil(_gap(L, closed, 1, end_ext) / spacing)))
                cs.append(_Comp(pts=pts, closed=closed, length=L, need=need))
            comps.append(cs)
        # parents: old components within reach of each new one
        reach = self._vref * dtk * 1.5 + 3 * grid.h
        for k in range(1, K):
            old = comps[k - 1]
            if not old:
                continue
            opts = np.vstack([c.pts for c in old])
            lab = np.concatenate([np.full(len(c.pts), i) for i, c in enumerate(old)])
            tree = cKDTree(opts)
            for jn, c in enumerate(comps[k]):
                d, ii = tree.query(c.pts, distance_upper_bound=reach)
                par = sorted({int(lab[q]) for q, dd in zip(ii, d, strict=True) if np.isfinite(dd)})
                if not par:  # nothing within reach: the nearest old front
                    d, ii = tree.query(c.pts)
                    par = [int(lab[ii[int(np.argmin(d))]])]
                c.parents = par
                for q in par:
                    old[q].children.append(jn)
        # small pockets: a front whose lineage vanishes (no merge) within `pocket_depth`
        # of advance sweeps a pocket that the robots passing its entrance see; it gets none
        small = self.params.pocket_fraction * self._arith["d_eff"] / max(self._v, 1e-9)
        life: list[list[float]] = [[0.0] * len(cs) for cs in comps]
        for k in range(K - 1, -1, -1):
            for i, c in enumerate(comps[k]):
                if k + 1 == K or not c.children:
                    life[k][i] = 0.0 if k + 1 < K else math.inf
                    continue
                if any(len(comps[k + 1][j].parents) > 1 for j in c.children):
                    life[k][i] = math.inf
                else:
                    life[k][i] = dtk + max(life[k + 1][j] for j in c.children)
        for k in range(K):
            for i, c in enumerate(comps[k]):
                if life[k][i] <= small and k > 0:
                    c.need = 0
        # peak needs, backwards: what a component's descendants need; a merged front's
        # need is shared among its parents in proportion to theirs (the robots it gets
        # come from all of them)
        if self.params.recycle:  # freed robots rejoin: the simultaneous need counts
            peaks = simultaneous_peaks([np.array([c.need for c in cs], float) for cs in comps],
                                       [[c.parents for c in cs] for cs in comps])
            for k in range(K):
                for i, c in enumerate(comps[k]):
                    c.peak = float(peaks[k][i])
            return comps, knots
        for k in range(K - 1, -1, -1):
            for c in comps[k]:
                down = 0.0
                if k + 1 < K:
                    for j in c.children:
                        ch = comps[k + 1][j]
                        tot = sum(comps[k][q].need for q in ch.parents)
                        down += ch.peak * c.need / tot if tot else 0.0
                c.peak = max(float(c.need), down)
        return comps, knots

    def _needs(self, comps) -> int:
        """Robots the plan needs: the initial fronts' peak needs, plus what merges free."""
        need = int(math.ceil(sum(c.peak for c in comps[0]) - 1e-9)) if comps else 0
        self._needs_cache = need
        return need

    def _paths(self) -> SeaPaths:
        """Shortest paths through the planning sea (built on first use)."""
        sea = self._plan_sea | self._sea_swept
        rr, cc, ww, idx = sea_graph(sea, self._grid.h)
        nn = int(sea.sum())
        G = coo_matrix((np.concatenate([ww, ww]), (np.concatenate([rr, cc]), np.concatenate([cc, rr]))),
                       shape=(nn, nn)).tocsr()
        return SeaPaths(self._grid, G, idx)

    def _paths_cached(self) -> SeaPaths:
        """:meth:`_paths`, built once per plan (the plan's moves, detours and cleaners)."""
        if self._paths_memo is None:
            self._paths_memo = self._paths()
        return self._paths_memo

    def _crossing_land(self, a: Array, b: Array) -> list[int]:
        """Robots whose straight move from ``a`` to ``b`` passes over a cell off the planning sea."""
        g = self._grid
        sea = self._plan_sea | self._sea_swept
        bad = np.zeros(len(a), bool)
        # samples at most half a cell apart: a peninsula one cell wide is never stepped over
        longest = float(np.max(np.linalg.norm(b - a, axis=1), initial=0.0))
        for u in np.linspace(0.0, 1.0, max(9, int(math.ceil(2.0 * longest / g.h)) + 1))[1:]:
            p = a + u * (b - a)
            i, j = g.cell_of(p[:, 0], p[:, 1])
            i = np.clip(i, 0, g.ny - 1)
            j = np.clip(j, 0, g.nx - 1)
            bad |= ~sea[i, j]
        return [int(q) for q in np.flatnonzero(bad)]

    def _slots(self, comp: _Comp, m: int, end_ext: float) -> tuple[Array, float]:
        """``m`` slots on a front (smoothed, off land) and the chain's largest gap (m)."""
        w = self._smooth
        if w > 0 and m > 0:
            curve = smooth_polyline(comp.pts, comp.closed, w, 0.5 * self._grid.h)
            S = arc_slots(curve, comp.closed, m, end_ext)
            L = _length(curve)
        else:
            S = arc_slots(comp.pts, comp.closed, m, end_ext)
            L = comp.length
        gap = _gap(L, comp.closed, m, end_ext) if m else math.inf
        return self._snap(S), gap

    def _build(self, grid, Tf, spacing, end_ext, n, vref, t0) -> FrontsPlan:
        """The fronts' plan: knots, chains and the time law (see the module docstring).

        Long because the knots are built in one pass over the level sets, with the chains'
        state carried from knot to knot.
        """
        comps, knots = self._trace(grid, Tf, spacing, end_ext)
        self._needs(comps)
        K = len(knots)
        dtk = float(knots[1] - knots[0]) if K > 1 else self.params.knot_dt
        pts = np.zeros((K, n, 2))
        active = np.zeros((K, n), bool)
        owners = -np.ones((K, n), np.int64)
        owner = -np.ones(n, np.int64)  # component index at the current knot, -1: idle
        # start: robots shared among the initial fronts by their peak needs
        c0 = comps[0]
        if not c0:
            raise InputError("the fronts strategy found no front in the sea (is the world empty?)")
        sent = self._sentinels
        n_front = n - len(sent)
        counts = _share(n_front, [c.peak for c in c0])
        pos = np.zeros((n, 2))
        # sentinels: the last robots, launched from the shore to the inlets' entrances
        pos[n_front:] = sent
        owner[n_front:] = -2
        r = 0
        gaps = np.zeros(K)
        for jc, c in enumerate(c0):
            m = counts[jc]
            pos[r: r + m], g = self._slots(c, m, end_ext)
            owner[r: r + m] = jc
            r += m
            if m:
                gaps[0] = max(gaps[0], g)
        pts[0] = pos
        owners[0] = owner
        active[0] = owner >= 0
        nfronts = np.array([len(cs) for cs in comps])
        split_events = 0
        recycled = 0
        step = np.zeros(K)
        recycle = self.params.recycle
        transit: dict[int, Array] = {}  # robot -> what is left of its path through the sea
        join_reach = 2.0 * vref * dtk + 2.0 * grid.h
        release = 2.0 * spacing
        # what a robot has to spare for sliding along its front, per knot
        budget = math.inf if self.params.respace_budget is None else self.params.respace_budget * dtk
        paths: SeaPaths | None = None
        self._late_log: list = []
        actual_gap = np.zeros(K)  # widest gap of the robots' planned positions (lags included)
        unheld = np.zeros(K)  # robots-needed minus robots-present on the fronts, per knot
        for k in range(1, K):
            old, new = comps[k - 1], comps[k]
            new_owner = -np.ones(n, np.int64)
            new_owner[n_front:] = -2
            target = pos.copy()
            groups = _groups(len(old), [c.parents for c in new])
            # recycling: a free robot (its front vanished) near a front joins its chain;
            # one farther away travels to the nearest front through the sea
            joins: dict[int, list[int]] = {}
            free = [q for q in np.flatnonzero(owner == -1) if q not in transit]
            if recycle and free and new:
                live = [j for j, c in enumerate(new) if c.need > 0] or list(range(len(new)))
                cp = np.vstack([new[j].pts for j in live])
                cl = np.concatenate([np.full(len(new[j].pts), j) for j in live])
                dq, iq = cKDTree(cp).query(pos[free])
                for q, dd, ii in zip(free, dq, iq, strict=True):
                    j = int(cl[ii])
                    if dd <= join_reach:
                        joins.setdefault(j, []).append(int(q))
                        continue
                    if paths is None:
                        paths = self._paths_cached()
                    path = paths.path(pos[q], new[j].pts)
                    if path is not None and len(path) > 1:
                        transit[int(q)] = path
                        recycled += 1
            kgap = 0.0
            chains: list[tuple[Array, Array, Array | None]] = []  # robots, ranks, front ends
            for olds, news in groups:
                rob = np.flatnonzero(np.isin(owner, olds))
                extra = [q for j in news for q in joins.get(j, [])]
                if extra:
                    rob = np.concatenate([rob, np.asarray(extra, np.int64)])
                if not news or len(rob) == 0:
                    continue  # vanished fronts: their robots are free; fronts without robots leak
                if len(news) > len(olds):
                    split_events += 1
                if len(news) == 1:
                    lab_r = np.full(len(rob), news[0])
                else:
                    # robots shared among the fronts by their peak needs, each robot to a
                    # front so that the robots move the least (squared distances to the
                    # fronts, linear_sum_assignment)
                    m = _share(len(rob), [new[j].peak for j in news])
                    dcomp = np.stack([cKDTree(new[j].pts).query(pos[rob])[0] for j in news], axis=1)
                    cols = np.repeat(np.arange(len(news)), m)
                    ri, ci = linear_sum_assignment(dcomp[:, cols] ** 2)
                    rob = rob[ri]
                    lab_r = np.asarray(news)[cols[ci]]
                for j in news:
                    R = rob[lab_r == j]
                    if new[j].need > 0:
                        unheld[k] += max(0, new[j].need - len(R))
                    if not len(R):
                        continue
                    c = new[j]
                    curve = (smooth_polyline(c.pts, c.closed, self._smooth, 0.5 * grid.h)
                             if self._smooth > 0 else c.pts)
                    if recycle and len(R) > max(c.need, 1):
                        # robots left far from a front that has enough without them (the
                        # parts of two fronts that met have vanished) are freed, not
                        # re-spaced across the front: they join the nearest front
                        dR = cKDTree(curve).query(pos[R])[0]
                        near = dR <= release
                        if near.sum() >= max(c.need, 1) and not near.all():
                            R = R[near]
                    S, rank, gj = chain_slots(curve, c.closed, pos[R], end_ext, budget)
                    target[R] = self._snap(S)
                    new_owner[R] = j
                    chains.append((R, rank, None if c.closed else curve[[0, -1]]))
                    if c.need > 0:
                        kgap = max(kgap, gj)
            # the time law: a step takes its nominal time, or longer when the chains
            # would otherwise open (a gap between neighbours, or between an end robot
            # and its coast, above the spacing) while their robots move at
            # reference_speed toward their slots; a robot may lag behind its slot as
            # long as its chain stays closed. When even the slots leave a gap (too few
            # robots on a front) waiting does not help: the step keeps its time.
            mv = target - pos
            dist = np.linalg.norm(mv, axis=1)
            fac = 1.0
            if (chains and _widest(pos, mv, dist, vref * dtk, chains, end_ext) > spacing
                    and _widest(pos, mv, dist, 1e12, chains, end_ext) <= spacing):
                for fac in (1.5, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 1e9):
                    if (fac >= self.params.max_wait
                            or _widest(pos, mv, dist, vref * fac * dtk, chains, end_ext) <= spacing):
                        break
                fac = min(fac, self.params.max_wait)
            step[k] = fac * dtk
            actual_gap[k] = _widest(pos, mv, dist, vref * step[k], chains, end_ext) if chains else 0.0
            f = np.minimum(1.0, vref * step[k] / np.maximum(dist, 1e-9))
            # a robot goes straight to its slot unless that cuts across land: then it goes
            # along the shortest path through the sea
            new_pos = pos + mv * f[:, None]
            for q in self._crossing_land(pos, new_pos):
                if paths is None:
                    paths = self._paths_cached()
                path = paths.path(pos[q], target[q][None, :], limit=4.0 * float(dist[q]) + 4 * grid.h)
                if path is not None and len(path) > 1:
                    new_pos[q] = advance_along(np.vstack([pos[q], path[1:]]), float(vref * step[k]))[0]
            pos = self._snap(new_pos)
            # robots in transit go along their paths at reference_speed
            for q in list(transit):
                if new_owner[q] >= 0:
                    del transit[q]
                    continue
                pos[q], transit[q] = advance_along(transit[q], vref * step[k])
                if len(transit[q]) <= 1:
                    del transit[q]
            owner = new_owner
            owners[k] = owner
            pts[k] = pos
            active[k] = (owner >= 0) | np.isin(np.arange(n), list(transit))
            gaps[k] = kgap
        detours = self._detours(pts)
        tau = knots
        knots = np.cumsum(step)  # real time of each knot
        sweep_time = float(knots[-1])
        # hold for a while after the sweep
        tk = np.concatenate([knots, knots[-1] + dtk * np.arange(1, 4)])
        allp = np.concatenate([pts, np.repeat(pts[-1:], 3, axis=0)])
        # shape-preserving cubic (no overshoot between knots: a natural spline through
        # knots of uneven spacing swings hundreds of metres past them, onto land)
        if self.params.spline == "linear":
            spline = LinearPath(t0 + tk, allp.reshape(len(tk), -1))
        elif self.params.spline == "cubic":
            spline = CubicSpline(t0 + tk, allp.reshape(len(tk), -1), axis=0, bc_type="clamped")
        else:
            spline = PchipInterpolator(t0 + tk, allp.reshape(len(tk), -1), axis=0)
        swept = np.isfinite(Tf) & self._sea
        info = {
            "sweep_time_s": sweep_time,
            "fronts_max": int(nfronts.max()),
            "splits": int(split_events),
            "chain_gap_max_m": float(gaps.max()),
            "sea_reached_fraction": float(swept.sum() / max(1, int(self._sea.sum()))),
            "arrival_time_max_s": float(np.max(Tf[swept])),
            "knots": int(K),
            "nominal_sweep_time_s": float(tau[-1]),
            "wait_fraction": float(1.0 - tau[-1] / max(sweep_time, 1e-9)),
            "recycled_robots": int(recycled),
            "chain_gap_actual_max_m": float(actual_gap.max(initial=0.0)),
            "open_knots": int((actual_gap > spacing + 1e-6).sum()),
            "open_time_s": float(step[actual_gap > spacing + 1e-6].sum()),
            "robots_short_max": int(unheld.max(initial=0)),
            "smooth_m": float(self._smooth),
        }
        self._straighten(spline, t0 + knots, pts, detours)
        info["detours"] = int(sum(len(v) for v in detours.values()))
        return FrontsPlan(knots=t0 + knots, points=pts, active=active, spline=spline,
                          sweep_time=sweep_time, fronts=nfronts, max_gap=gaps, info=info, tau=tau,
                          owner=owners, detours=detours)

    def _detours(self, pts: Array) -> dict[int, dict[int, Array]]:
        """Sea paths for the moves between knots whose straight chord crosses land.

        A robot in transit, or one sent round a headland to its slot, goes up to
        ``reference_speed x`` a long knot step along a path through the sea; the chord
        between its knot points (and the spline through them) can cut across the land
        the path went round (measured on the Seto sea: 5 km of a 5.4 km chord over
        land). Between those two knots its reference follows the path instead.
        """
        out: dict[int, dict[int, Array]] = {}
        paths = None
        h = self._grid.h
        geom = getattr(self.world, "geometry", None)
        if geom is not None:
            shapely.prepare(geom)
        for k in range(len(pts) - 1):
            bad = set(self._crossing_land(pts[k], pts[k + 1]))
            chord_out = None
            if geom is not None:  # land thinner than a cell: the raster does not see it
                chord_out = _outside_along(geom, pts[k], pts[k + 1], 0.25 * h)
                bad |= set(np.flatnonzero(chord_out > 0.5 * h).tolist())
            for q in sorted(bad):
                if paths is None:
                    paths = self._paths_cached()
                a, b = pts[k, q], pts[k + 1, q]
                chord = float(np.linalg.norm(b - a))
                path = paths.path(a, b[None, :], limit=4.0 * chord + 8.0 * h)
                if path is None or len(path) < 2:
                    continue
                path = np.vstack([a, path[1:-1], b])
                if chord_out is not None and len(path) > 2:
                    # keep whichever stays nearer the sea (a path on cells that touch O can
                    # cross a sliver of land too)
                    if _outside_along(geom, path[:-1], path[1:], 0.25 * h).max() >= chord_out[q]:
                        continue
                out.setdefault(k, {})[q] = path
        return out

    def _straighten(self, spline, knots: Array, pts: Array, detours: dict[int, dict[int, Array]],
                    samples: int = 7) -> None:
        """Chords for the knot intervals where the spline bows over land.

        The shape-preserving cubic stays in the box of its two knot points, not on the
        chord between them: over a long (waited) knot step it bowed 614 m over land
        where the chord stayed at sea (Seto sea, a 24 km move in 4 h). Where the
        spline goes more than half a cell outside O and the chord less, the robot's
        reference follows the chord (a two-point detour).
        """
        geom = getattr(self.world, "geometry", None)
        if geom is None or len(knots) < 2 or isinstance(spline, LinearPath):
            return  # (linear references already follow the chords)
        h = self._grid.h
        K, n = len(knots), pts.shape[1]
        u = (np.arange(samples) + 1.0) / (samples + 1.0)
        tt = knots[:-1, None] + u[None, :] * np.diff(knots)[:, None]
        W = spline(tt.ravel()).reshape(K - 1, samples, n, 2)
        inside = shapely.contains_xy(geom, W[..., 0].ravel(), W[..., 1].ravel()).reshape(K - 1, samples, n)
        cand = np.argwhere(~inside.all(axis=1))
        for k, q in cand:
            if q in detours.get(int(k), {}):
                continue
            out_pts = W[k, :, q][~inside[k, :, q]]
            bow = float(shapely.distance(geom, shapely.points(out_pts)).max())
            if bow <= 0.5 * h:
                continue
            a, b = pts[k, q], pts[k + 1, q]
            if _outside_along(geom, a[None], b[None], 0.25 * h)[0] < bow:
                detours.setdefault(int(k), {})[int(q)] = np.vstack([a, b])

    # ------------------------------------------------------------------ running
    @property
    def duration(self) -> float | None:
        """The sweep (s), until the last front vanishes."""
        return None if self.plan is None else self.plan.sweep_time

    def references(
        self, t: float, fleet_state: Array, secure_zone: SecureZoneView | None = None
    ) -> Reference:
        """Reference points at ``t``: the plan's spline (a function of ``t`` only), and
        the cleaners' paths, re-planned at each new secure zone (:mod:`.cleaners`)."""
        if self.squad is None and self.lookout_squad is None:
            return self._plan_references(t)
        if self.squad is not None and secure_zone is not None:
            self.squad.update(secure_zone)
        ref = self._plan_references(t)
        ws, dws = [ref.w], [ref.dw]
        for sq in (self.squad, self.lookout_squad):
            if sq is not None:
                a, b = sq.references(t)
                ws.append(a)
                dws.append(b)
        w, dw = np.vstack(ws), np.vstack(dws)
        ddw = np.vstack([ref.ddw, np.zeros((len(w) - len(ref.w), 2))])
        idle = np.zeros(len(w), bool)
        idle[len(ref.w):] = np.linalg.norm(dw[len(ref.w):], axis=1) == 0
        return Reference(*self._loiter(t, w, dw, ddw, idle))

    # ------------------------------------------------------------------ rehearsal
    @property
    def wants_rehearsal(self) -> bool:
        """Whether :meth:`rehearse` should run before the mission (the plan has lookouts)."""
        return self.lookout_squad is not None

    def rehearse(self, observe: Callable[[Array, Array], Iterator[SecureZoneView]],
                 times: Array) -> dict[str, Any]:
        """Schedule the lookouts from rehearsals of the plan (:mod:`.lookouts`).

        Parameters
        ----------
        observe
            ``observe(times, positions)``: the secure zones the mission's observer (eq. 2,
            its footprints) gives for robots at ``positions`` (``(K, m, 2)``) at ``times``,
            one :class:`SecureZoneView` per sample, in order.
        times
            The mission's sample times (s).

        Returns
        -------
        dict
            What each round found (leaks, visits), also in ``info()["lookouts_log"]``.
        """
        sq = self.lookout_squad
        if sq is None:
            return {}
        times = np.asarray(times, float)
        visits: list[Visit] = []
        rounds = []
        for r in range(self.params.rehearsals):
            sq.plan(visits, self._route)
            pos = np.stack([np.vstack([self._plan_references(float(t)).w, sq.references(float(t))[0]])
                            for t in times])
            new, first = self._new_leaks(observe(times, pos), visits)
            rounds.append({"round": r, "new_leaks": len(first), "visits_before": len(visits),
                           "leaks": first[:50], **sq.log})
            if not new:
                break
            visits = merge_visits(visits + new, 0.1 * self.context.range_m)
        else:
            sq.plan(visits, self._route)
        log = {"rounds": rounds, **sq.log, "visits_planned": len(visits),
               "robots_on_plan": int(self.plan.points.shape[1])}
        self.plan.info["lookouts_log"] = log
        return log

    def _new_leaks(self, zones: Iterator[SecureZoneView], visits: list[Visit]) -> tuple[list[Visit], list]:
        """Visits for the leaks that appear in a rehearsal's ``zones`` (a leak that grew
        out of the last sample's leaks is not new), and ``[t, x, y, cells, again]`` of
        each: three points a quarter of ``d`` around the leak's cell nearest its centre
        (seen from one side only, X slips round the islet or headland that hides it),
        from two samples before it appeared to one after; one point held for the rest
        of the mission where a visit of an earlier round did not stop it."""
        dt = float(self.context.dt_s)
        d = float(self.context.range_m)
        ang = 2.0 * np.pi * np.arange(3) / 3.0
        ring = 0.25 * d * np.column_stack([np.cos(ang), np.sin(ang)])
        new: list[Visit] = []
        first: list[list] = []
        prev = index = None
        grow = 0
        for zone in zones:
            if index is None:
                index = plan_index(self, zone.grid)
                # X moves vbar dt a sample and the band behind the fronts v dt
                grow = int(math.ceil((self.context.intruder_speed_mps + self._v) * dt / zone.grid.h)) + 2
            lab, m = leak_labels(self, zone, index)
            old = None if prev is None or not m else binary_dilation(prev, iterations=grow)
            xc, yc = zone.grid.centers()
            for b, box in enumerate(find_objects(lab), start=1):  # each leak in its own box
                ii, jj = np.nonzero(lab[box] == b)
                ii, jj = ii + box[0].start, jj + box[1].start
                if old is not None and old[ii, jj].any():
                    continue
                P = np.column_stack([xc[jj], yc[ii]])
                c = P[int(np.argmin(np.linalg.norm(P - P.mean(axis=0), axis=1)))]
                goal = self._snap(c[None, :])[0]
                again = any(math.hypot(v.point[0] - goal[0], v.point[1] - goal[1]) < 0.5 * d
                            and v.t_from < zone.t for v in visits)
                first.append([float(zone.t), float(goal[0]), float(goal[1]), int(len(ii)), bool(again)])
                for g in ([goal] if again else self._snap(c + ring)):
                    new.append(Visit(point=(float(g[0]), float(g[1])),
                                     t_from=max(0.0, float(zone.t) - 2 * dt),
                                     t_to=math.inf if again else float(zone.t) + dt))
            prev = lab > 0
        return new, first

    def initial_states(self, x0: Array) -> Array:
        """``x0`` (the states :meth:`reset` returned) with the lookouts where the
        rehearsal starts them (their first visits)."""
        if self.lookout_squad is None:
            return x0
        x = x0.copy()
        p = self.lookout_squad.initial_points()
        x[len(x) - len(p):, :2] = p
        return x

    def _route(self, a: Array, b: Array) -> Array:
        path = sea_route(self, a, b)
        return np.vstack([a, b]) if path is None or len(path) < 2 else path

    def _plan_references(self, t: float) -> Reference:
        """The plan's reference points at ``t`` (its spline, detours and holding circles)."""
        plan = self._need()
        n = plan.points.shape[1]
        t_end = float(plan.spline.x[-1])
        tt = min(max(float(t), float(plan.spline.x[0])), t_end)
        w = plan.spline(tt).reshape(n, 2)
        if t >= t_end or t < plan.spline.x[0]:
            dw = np.zeros((n, 2))
            ddw = np.zeros((n, 2))
            idle = np.ones(n, bool) if t >= t_end else np.zeros(n, bool)
        else:
            dw = plan.spline(tt, nu=1).reshape(n, 2)
            ddw = plan.spline(tt, nu=2).reshape(n, 2)
            k = int(np.clip(np.searchsorted(plan.knots, tt, side="right") - 1, 0, len(plan.knots) - 1))
            idle = ~plan.active[k] & ~plan.active[min(k + 1, len(plan.knots) - 1)]
            if k in plan.detours and k + 1 < len(plan.knots):
                span = float(plan.knots[k + 1] - plan.knots[k])
                u = (tt - float(plan.knots[k])) / max(span, 1e-9)
                for q, path in plan.detours[k].items():
                    seg = np.diff(path, axis=0)
                    L = float(np.linalg.norm(seg, axis=1).sum())
                    p, rest = advance_along(path, u * L)
                    tan = rest[1] - rest[0] if len(rest) > 1 else seg[-1]
                    tan = tan / max(float(np.linalg.norm(tan)), 1e-12)
                    w[q] = p
                    dw[q] = tan * (L / max(span, 1e-9))
                    ddw[q] = 0.0
                    idle[q] = False
        return Reference(*self._loiter(t, w, dw, ddw, idle))

    def _loiter(self, t: float, w: Array, dw: Array, ddw: Array, idle: Array) -> tuple[Array, Array, Array]:
        """Holding circles for the ``idle`` robots (within the robots' sea)."""
        n = len(w)
        if idle.any():
            # a robot that holds circles slowly about its point: a unicycle cannot stop
            # (det A = -v in eq. 1), and one left at its lowest speed drifts off
            r = np.full(int(idle.sum()), self.params.loiter_radius)
            room = getattr(self, "_room", None)
            if room is not None:  # the circle stays within the robots' sea
                g = self._grid
                i, j = g.cell_of(w[idle, 0], w[idle, 1])
                free = room[np.clip(i, 0, g.ny - 1), np.clip(j, 0, g.nx - 1)] - g.h
                r = np.clip(free, 0.25 * self.params.loiter_radius, r)
            om = self.params.loiter_speed / r
            ph = om * float(t) + 2.0 * np.pi * np.arange(n)[idle] / max(n, 1)
            c, sn = np.cos(ph)[:, None], np.sin(ph)[:, None]
            r = r[:, None]
            om = om[:, None]
            w[idle] = w[idle] + r * np.hstack([c, sn])
            dw[idle] = r * om * np.hstack([-sn, c])
            ddw[idle] = -r * om * om * np.hstack([c, sn])
        return w, dw, ddw

    def _need(self) -> FrontsPlan:
        if self.plan is None:
            raise RuntimeError("call reset() first")
        return self.plan

    def info(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name}
        d.update({k: v for k, v in asdict(self.params).items() if k != "seeds"})
        d["seeds_given"] = self.params.seeds if isinstance(self.params.seeds, str) else [
            list(q) for q in self.params.seeds]
        if self.plan is not None:
            d.update(self.plan.info)
        if self.squad is not None:
            d["cleaners_log"] = dict(self.squad.log)
        if self.lookout_squad is not None:
            d["lookouts_schedule"] = dict(self.lookout_squad.log)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}

    def front_points(self, t: float) -> list[Array]:
        """The fronts at ``t`` (metric polylines), for drawing and tests."""
        if self.plan is None:
            return []
        if getattr(self, "_contours", None) is None:
            self._contours = contours(self._grid, self._T)
        return [p for p, _ in level_components(self._grid, self._T, self.level_at(t),
                                               generator=self._contours)]

    def level_at(self, t: float) -> float:
        """The nominal arrival time the fronts have reached at time ``t``."""
        p = self._need()
        return float(np.interp(t, p.knots, p.tau))

    def arrival_times(self) -> tuple[Grid, Array]:
        """The planning raster and the nominal time the fronts reach each of its cells (s).

        ``inf`` where the fronts never pass (land, inlets left out). The mission's time
        of a nominal time ``tau`` is ``numpy.interp(tau, plan.tau, plan.knots)``; with
        :attr:`FrontsPlan.owner` and :attr:`FrontsPlan.points` (each robot's front and
        planned position at each knot) a closed-loop mode can warp the plan.
        """
        self._need()
        return self._grid, self._T

    def swept_mask(self, t: float) -> Array:
        """Planning-raster cells behind the fronts at ``t`` (arrival time at most ``t``)."""
        return self._T <= self.level_at(t)

    def curve(self, t: float) -> Array | None:
        """The fronts at ``t`` joined by NaN rows (one polyline to draw), or ``None``."""
        if self.plan is None or t > float(self.plan.knots[-1]):
            return None
        parts = self.front_points(t)
        if not parts:
            return None
        out = []
        for p in parts:
            out.extend([p, np.full((1, 2), np.nan)])
        return np.vstack(out[:-1])


def _outside_along(geom, a: Array, b: Array, step: float) -> Array:
    """Largest distance (m) outside ``geom`` of the points every ``step`` along each
    segment ``a[i] -> b[i]`` (0 for a segment that stays in it)."""
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    L = np.linalg.norm(b - a, axis=1)
    m = np.maximum(2, np.ceil(L / step).astype(int) + 1)
    seg = np.repeat(np.arange(len(a)), m)
    u = np.concatenate([np.linspace(0.0, 1.0, int(k)) for k in m])
    p = a[seg] + u[:, None] * (b[seg] - a[seg])
    out = ~shapely.contains_xy(geom, p[:, 0], p[:, 1])
    d = np.zeros(len(p))
    if out.any():
        d[out] = shapely.distance(geom, shapely.points(p[out]))
    worst = np.zeros(len(a))
    np.maximum.at(worst, seg, d)
    return worst


def _widest(pos: Array, move: Array, dist: Array, reach: float,
            chains: list[tuple[Array, Array, Array | None]], end_ext: float) -> float:
    """Largest gap of the chains when every robot moves ``reach`` metres toward its slot."""
    fr = np.minimum(1.0, reach / np.maximum(dist, 1e-9))
    P = pos + move * fr[:, None]
    return max((chain_gaps(P[R], rank, ends, end_ext) for R, rank, ends in chains), default=0.0)


def _share(n: int, weights: list[float]) -> list[int]:
    """``n`` robots shared in proportion to ``weights``, at least one each while they last."""
    k = len(weights)
    if k == 0:
        return []
    pos = [i for i, w in enumerate(weights) if w > 0]
    if pos and len(pos) < k:  # fronts that need no robot get none
        sub = _share(n, [weights[i] for i in pos])
        out = [0] * k
        for i, m in zip(pos, sub, strict=True):
            out[i] = m
        return out
    if n <= k:
        order = np.argsort(-np.asarray(weights))
        out = [0] * k
        for i in order[:n]:
            out[int(i)] = 1
        return out
    w = np.maximum(np.asarray(weights, float), 1e-9)
    base = np.ones(k, np.int64)
    rest = n - k
    # largest remainder on (share - 1), the share being proportional to the weights
    share = n * w / w.sum() - 1.0
    share = np.maximum(share, 0.0)
    if share.sum() > 0:
        share = share * rest / share.sum()
    fl = np.floor(share).astype(np.int64)
    left = rest - int(fl.sum())
    order = np.argsort(-(share - fl))
    fl[order[:left]] += 1
    return [int(x) for x in base + fl]


def _groups(n_old: int, parents: list[list[int]]) -> list[tuple[list[int], list[int]]]:
    """Connected groups of old and new components (union-find over parent links)."""
    up = list(range(n_old))

    def find(a):
        while up[a] != a:
            up[a] = up[up[a]]
            a = up[a]
        return a

    for par in parents:
        for q in par[1:]:
            ra, rb = find(par[0]), find(q)
            if ra != rb:
                up[ra] = rb
    olds: dict[int, list[int]] = {}
    for i in range(n_old):
        olds.setdefault(find(i), []).append(i)
    news: dict[int, list[int]] = {}
    for j, par in enumerate(parents):
        if par:
            news.setdefault(find(par[0]), []).append(j)
    return [(olds[r], news.get(r, [])) for r in olds]
