"""Cleaners: robots that read the secure zone and look into what leaked behind the fronts.

With line-of-sight footprints (land blocks detection) a chain passing a coast cannot see
behind every headland: a cove or a nook hidden from every robot of the chain keeps its
possible intruders, and once the chain has passed they flow back into the swept sea at
``vbar`` (measured on the bay's geodesic fronts: the first leak 0.5 h into the sweep, in a
nook where the mouth line meets Cape Ortegal's coast; the continuous line-of-sight oracle
has it too). Such a leak starts small, near the coast, just behind a front's end, and a
robot that comes close while it is small sees all of it: X is then empty there for good
(X only grows from X, eq. 2).

This is the paper's "boundary following law" in its simplest form: a few robots kept
back from the chains (``strategy.cleaners``) read the guaranteed secure zone at each
observer sample (:attr:`~securezone.fleet.strategies.base.Strategy.needs_secure_zone`),

- find the *leaks*: connected parts of ``X = O \\ S`` in cells the fronts swept more than
  three cells and a sample of advance ago, outside the inlets the plan closes off or
  leaves out;
- send the nearest cleaners to them (:func:`scipy.optimize.linear_sum_assignment` on
  distances; one per disk of radius ``d / 2`` a leak covers), each through the sea to
  the leak's cell nearest to it;
- keep the others on stand-by on the fronts where they were ``lag_s`` ago: their ends
  first (a front's end sliding along a coast is where new leaks appear), then the
  points farthest from those chosen;
- keep a cleaner that stayed near a leak for ``give_up_s`` without clearing it where it
  is, watching it (an inlet that bends out of sight: it stays unproven but does not
  flow out); a leak a cleaner cannot get closer to is left to the others.

What a cleaner must know: the secure zone at the last sample (shared, a bit raster), the
plan (shared before the mission) and its own path since that sample; it never reads
another robot's state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.ndimage import binary_dilation, label
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from .base import SecureZoneView
from .chains import advance_along

if TYPE_CHECKING:
    from .fronts import FrontsStrategy

Array = np.ndarray


def leak_labels(fronts: FrontsStrategy, zone: SecureZoneView, index: tuple[Array, Array, Array],
                given_up: Array | None = None) -> tuple[Array, int]:
    """Leaks of a fronts plan in a secure zone: connected parts (8-neighbours) of X.

    A leak is a cell of ``X = O \\ S`` that the fronts swept more than three planning
    cells and a sample of advance ago (there the chain's robots have passed: they lag
    their slots by at most about a sample), outside the inlets the plan closes off or
    leaves out, and outside ``given_up``.

    Parameters
    ----------
    fronts
        The planned fronts.
    zone
        The secure zone (observer grid).
    index
        ``(i, j, ok)``: the planning-raster cell of every observer cell
        (:func:`plan_index`).
    given_up
        Observer cells not counted.

    Returns
    -------
    labels, count
        ``scipy.ndimage.label`` of the leaks.
    """
    i, j, ok = index
    T = fronts._T[i, j]
    band = 3.0 * fronts._grid.h / max(fronts._v, 1e-9) + fronts.context.dt_s
    behind = ok & np.isfinite(T) & (T <= fronts.level_at(zone.t) - band) & ~fronts._excluded[i, j]
    leak = behind & ~zone.secure & fronts._sea[i, j]
    if given_up is not None:
        leak &= ~given_up
    return label(leak, structure=np.ones((3, 3), bool))


def plan_index(fronts: FrontsStrategy, grid) -> tuple[Array, Array, Array]:
    """Planning-raster cell ``(i, j, inside)`` of every cell of ``grid`` (the observer's)."""
    pg = fronts._grid
    xc, yc = grid.centers()
    i, j = pg.cell_of(np.broadcast_to(xc[None, :], grid.shape), np.broadcast_to(yc[:, None], grid.shape))
    ok = (i >= 0) & (i < pg.ny) & (j >= 0) & (j < pg.nx)
    return np.clip(i, 0, pg.ny - 1), np.clip(j, 0, pg.nx - 1), ok


def sea_route(fronts: FrontsStrategy, a: Array, b: Array) -> Array | None:
    """A path through the plan's sea from ``a`` to ``b`` (first row ``a``, last ``b``).

    Searched within a few times the straight distance first (a search of the whole
    bay's sea costs a tenth of a second, and a mission makes thousands), then without a
    bound; ``None`` when the two are not connected.
    """
    paths = fronts._paths_cached()
    a0, b0 = paths.onto(np.vstack([a, b]))
    lim = 4.0 * float(np.linalg.norm(b - a)) + 4.0 * fronts._grid.h
    path = paths.path(a0, b0[None, :], limit=lim)
    path = path if path is not None else paths.path(a0, b0[None, :])
    return None if path is None else np.vstack([a, path[1:-1], b])


@dataclass
class _Cleaner:
    """One cleaner's path (from its point at the last sample, at ``t0``)."""

    path: Array
    t0: float
    near_since: float | None = None
    best: tuple[float, float] | None = None  # closest it came to its leak, and when
    holding: bool = False  # watching a source it cannot clear, for the rest of the mission


@dataclass
class CleanerSquad:
    """The cleaners of a fronts plan (see the module docstring).

    Parameters
    ----------
    fronts
        The planned :class:`~securezone.fleet.strategies.fronts.FrontsStrategy`.
    start
        ``(k, 2)`` the cleaners' initial points.
    speed
        Reference speed (m/s).
    lag_s
        Stand-by: the ends of the fronts where they were this long ago.
    call_m
        Cleaners within this distance (m) of a leak may be sent to it (the nearest one
        always is); the others stay on stand-by.
    give_up_s
        A leak that stays while a cleaner holds within a third of ``d`` of its target
        this long is given up (left to the rest of the mission).
    """

    fronts: FrontsStrategy
    start: Array
    speed: float
    lag_s: float = 1800.0
    give_up_s: float = 5400.0
    call_m: float = 20000.0
    cleaners: list[_Cleaner] = field(default_factory=list)
    t_zone: float | None = None
    log: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.cleaners = [_Cleaner(path=p[None, :].copy(), t0=0.0) for p in self.start]
        self.log = {"samples_with_leaks": 0, "leak_cells_max": 0, "assignments": 0, "given_up_cells": 0,
                    "holding": 0}
        self._given_up: Array | None = None
        self._map: tuple[Array, Array, Array] | None = None

    # ---------------------------------------------------------------- geometry
    def _plan_index(self, grid) -> tuple[Array, Array, Array]:
        """Planning-raster cell of every observer cell (the two grids may differ)."""
        if self._map is None:
            self._map = plan_index(self.fronts, grid)
        return self._map

    def leaks(self, zone: SecureZoneView) -> tuple[Array, int]:
        """Labelled leaks (observer grid) at ``zone.t`` and their number."""
        return leak_labels(self.fronts, zone, self._plan_index(zone.grid), self._given_up)

    def _standby(self, t: float, k: int) -> Array:
        """``k`` points to wait at, on the fronts where they were ``lag_s`` ago: the ends
        of the open fronts first (a front's end sliding along a coast is where the chain
        misses what a headland hides), then the points of the fronts farthest from
        those already chosen (a closed front has no ends; an islet it passed over hides
        its lee)."""
        f = self.fronts
        tt = max(float(f.plan.knots[0]), t - self.lag_s)
        lines = f.front_points(tt)
        if not lines or k <= 0:
            return np.zeros((0, 2))
        ends = [p[[0, -1]] for p in lines if not np.allclose(p[0], p[-1])]
        cand = np.vstack(lines)
        chosen = list(np.vstack(ends)) if ends else [cand[0]]
        chosen = chosen[:k]
        d = np.min(np.linalg.norm(cand[:, None, :] - np.asarray(chosen)[None, :, :], axis=2), axis=1)
        while len(chosen) < k:
            q = int(np.argmax(d))
            if d[q] <= 0:
                break
            chosen.append(cand[q])
            d = np.minimum(d, np.linalg.norm(cand - cand[q], axis=1))
        return f._snap(np.asarray(chosen))

    # ---------------------------------------------------------------- control
    def point(self, q: int, t: float) -> tuple[Array, Array]:
        """Cleaner ``q``'s reference point and velocity at ``t``."""
        c = self.cleaners[q]
        path = c.path
        if len(path) < 2:
            return path[-1].copy(), np.zeros(2)
        s = self.speed * max(0.0, t - c.t0)
        p, rest = advance_along(path, s)
        if len(rest) < 2:
            return p, np.zeros(2)
        tan = rest[1] - rest[0]
        n = float(np.linalg.norm(tan))
        return p, (tan / n * self.speed if n > 0 else np.zeros(2))

    def update(self, zone: SecureZoneView) -> None:
        """New sample: find the leaks, assign cleaners, plan their paths (from where
        their reference points are: a cleaner needs the shared zone and the plan only)."""
        if self.t_zone is not None and zone.t <= self.t_zone:
            return
        self.t_zone = t = float(zone.t)
        lab, m = self.leaks(zone)
        here = np.array([self.point(q, t)[0] for q in range(len(self.cleaners))])
        pool = [q for q, c in enumerate(self.cleaners) if not c.holding]
        routes: dict[int, Array] = {}  # cleaner -> its path through the sea
        targets: dict[int, tuple[int, float]] = {}  # cleaner -> (leak, distance to its goal)
        if m and pool:
            self.log["samples_with_leaks"] += 1
            self._send(zone.grid, lab, m, here, pool, routes, targets)
            self._hold_or_give_up(t, lab, routes, targets)
        free = [q for q in pool if q not in routes and not self.cleaners[q].holding]
        if free:
            S = self._standby(t, len(free))
            if len(S):
                cost = np.linalg.norm(here[free][:, None, :] - S[None, :, :], axis=2)
                cost = np.tile(cost, (1, int(np.ceil(len(free) / len(S)))))
                for a, b in zip(*linear_sum_assignment(cost), strict=True):
                    q, goal = free[a], S[b % len(S)]
                    path = sea_route(self.fronts, here[q], goal)
                    routes[q] = path if path is not None and len(path) >= 2 else np.vstack([here[q], goal])
        for q, cl in enumerate(self.cleaners):
            route = routes.get(q)
            # holding, or nothing to do: circle where it is; else from where it is now
            cl.path = here[q][None, :] if route is None else np.vstack([here[q], route[1:]])
            cl.t0 = t

    def _send(self, grid, lab: Array, m: int, here: Array, pool: list[int],
              routes: dict[int, Array], targets: dict[int, tuple[int, float]]) -> None:
        """Cleaners of ``pool`` to the leaks, each through the sea to the leak's cell
        nearest to it.

        Each leak gets one cleaner per disk of radius ``d / 2`` it covers, from those
        within ``call_m`` of it (at least the nearest). Measured against the nearest
        cell through the sea and against the cell nearest to the leak's centroid, the
        straight-line nearest cell proves more (Kvarner with line of sight, 20 cleaners,
        before paths started from sea cells: 53 % against 42 % and 47 %): a cleaner
        stopped by a wall thinner than a cell next to a hidden cove watches the side of
        the wall that intruders cross to (the raster's dilation does not stop at land
        thinner than a cell).
        """
        idx = np.flatnonzero(lab.ravel())
        ii, jj = np.unravel_index(idx, lab.shape)
        self.log["leak_cells_max"] = max(self.log["leak_cells_max"], int(len(idx)))
        xc, yc = grid.centers()
        P = np.column_stack([xc[jj], yc[ii]])
        L = lab.ravel()[idx]
        H = here[pool]
        D = np.empty((len(pool), m))
        near = np.empty((len(pool), m, 2))
        for b in range(1, m + 1):  # each cleaner's distance to each leak's nearest cell
            Pb = P[L == b]
            dist, k = cKDTree(Pb).query(H)
            D[:, b - 1] = dist
            near[:, b - 1] = Pb[k]
        size = np.bincount(L, minlength=m + 1)[1:] * grid.h**2
        d = self.fronts.context.range_m
        cap = np.minimum(len(pool), 1 + (size / (np.pi * (0.5 * d) ** 2)).astype(int))
        cols = np.repeat(np.arange(m), cap)
        Dc = D[:, cols]
        ok = (Dc <= self.call_m) | (Dc <= D.min(axis=0)[cols])
        r, c = linear_sum_assignment(np.where(ok, Dc, 1e15))
        for a, cc in zip(r, c, strict=True):
            if not ok[a, cc]:
                continue
            q, b = pool[a], int(cols[cc])
            goal = self.fronts._snap(near[a, b][None, :])[0]
            route = sea_route(self.fronts, here[q], goal)
            routes[q] = (np.vstack([here[q], route[1:-1], goal]) if route is not None and len(route) >= 2
                         else np.vstack([here[q], goal]))
            targets[q] = (b, float(np.linalg.norm(here[q] - goal)))
        self.log["assignments"] += len(targets)

    def _hold_or_give_up(self, t: float, lab: Array, routes: dict, targets: dict) -> None:
        """A leak that stays while its cleaner holds within ``d / 3`` of its goal for
        ``give_up_s`` is a source it cannot clear (an inlet that bends out of
        sight): the cleaner stays and watches it, so that it does not flow out. One that
        a cleaner cannot get closer to in that time is left to the others."""
        reach = self.fronts.context.range_m / 3.0
        for q, cl in enumerate(self.cleaners):
            if q not in targets:
                cl.near_since, cl.best = None, None
                continue
            b, dist = targets[q]
            if cl.best is None or dist < cl.best[0] - reach:  # progress: start again
                cl.best = (dist, t)
            cl.near_since = None if dist > reach else (t if cl.near_since is None else cl.near_since)
            held = cl.near_since is not None and t - cl.near_since >= self.give_up_s
            if not held and t - cl.best[1] < self.give_up_s:
                continue
            blob = binary_dilation(lab == b + 1, iterations=2)
            self._given_up = blob if self._given_up is None else (self._given_up | blob)
            self.log["given_up_cells"] = int(self._given_up.sum())
            cl.near_since, cl.best = None, None
            if held:
                cl.holding = True
                self.log["holding"] += 1
                routes.pop(q)
                targets.pop(q)

    def references(self, t: float) -> tuple[Array, Array]:
        """``(k, 2)`` points and velocities of the cleaners at ``t``: along their paths,
        moved into the robots' sea (a path runs through cell centres that may lie
        0.71 cell over land)."""
        pv = [self.point(q, t) for q in range(len(self.cleaners))]
        w = np.array([p for p, _ in pv]).reshape(-1, 2)
        return self.fronts._snap(w), np.array([v for _, v in pv]).reshape(-1, 2)
