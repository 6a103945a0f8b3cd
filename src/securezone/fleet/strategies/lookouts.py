"""Lookouts: robots sent, on a schedule fixed before the mission, where the fronts leak.

With line-of-sight footprints a chain passing a folded coast misses what its headlands
hide, and X flows out of each hidden nook behind the chain (docs/strategies.md: on the
bay's fronts 157 parts of the sea that no robot ever sees, most of them nooks of one to
ten cells). Cleaners (:mod:`.cleaners`) react to such leaks once the observer shows
them, by which time X has grown at ``vbar`` for a sample or more; but the plan is known
before the mission, and so is where it leaks.

The plan is *rehearsed*: the mission runs the guaranteed observer (eq. 2, the same
footprints) over the plan's own reference points at the sample times
(:meth:`~securezone.fleet.strategies.fronts.FrontsStrategy.rehearse`; the strategy gets
the secure zones from a function the mission hands it, so the fleet never imports the
observer). Every new leak (a connected part of X behind the fronts, the rule of
:func:`~securezone.fleet.strategies.cleaners.leak_labels`, that did not grow out of the
last sample's leaks) becomes *visits*: three points a quarter of ``d`` around its cell
nearest its centre (a robot on one side of an islet or a headland does not see its
lee), from two samples before it appeared until one after, when it is small. A place
that leaks again after a visit gets one visit that stays (a source a visit cannot
clear: it is watched). The visits are given to the ``lookouts`` robots kept back from
the plan (:func:`schedule`: in order of time, each to the lookout that gets there
soonest through the sea), and the rehearsal is run again with them, for a few rounds.

A lookout's reference is a function of time only, fixed before the mission: its path
and its waits. It needs nothing during the mission (no secure zone, no other robot's
state).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Array = np.ndarray

__all__ = ["LookoutSquad", "Visit", "merge_visits", "schedule"]


@dataclass(frozen=True)
class Visit:
    """Be at ``point`` from ``t_from`` to ``t_to`` (s; ``inf``: for the rest of the mission)."""

    point: tuple[float, float]
    t_from: float
    t_to: float


def merge_visits(visits: list[Visit], radius: float) -> list[Visit]:
    """One visit for visits within ``radius`` of each other whose times overlap (the
    union of their times, at the earlier one's point)."""
    out: list[Visit] = []
    for v in sorted(visits, key=lambda v: (v.t_from, v.point)):
        for k, u in enumerate(out):
            if (math.hypot(u.point[0] - v.point[0], u.point[1] - v.point[1]) <= radius
                    and v.t_from <= u.t_to and u.t_from <= v.t_to):
                out[k] = Visit(point=u.point, t_from=min(u.t_from, v.t_from), t_to=max(u.t_to, v.t_to))
                break
        else:
            out.append(v)
    return out


@dataclass
class _Timeline:
    """A lookout's reference: points at times, straight (in the sea) between them."""

    t: list[float]
    p: list[Array]
    holding: bool = False

    @property
    def free_at(self) -> float:
        return self.t[-1]

    @property
    def here(self) -> Array:
        return self.p[-1]


def schedule(start: Array, visits: list[Visit], speed: float,
             route: Callable[[Array, Array], Array], *, max_late_s: float = 3600.0,
             ) -> tuple[list[_Timeline], dict[str, Any]]:
    """Give ``visits`` to lookouts starting at ``start`` (``(k, 2)``), in order of time.

    Each visit goes to the lookout that reaches it soonest (straight-line distance, to
    rank; the route through the sea, to time it), among those used and not holding, or,
    when none is there in time, to one not used yet, which then starts at the visit; it
    leaves its last place as late as lets it arrive at ``t_from`` and stays to ``t_to``.
    A visit no lookout reaches by ``t_from + max_late_s`` is dropped (counted in the log).

    Parameters
    ----------
    start
        ``(k, 2)`` the lookouts' points at ``t = 0``.
    visits
        What to see; any order.
    speed
        Reference speed (m/s).
    route
        ``route(a, b)``: a path through the sea from ``a`` to ``b`` (``(m, 2)``, first row
        ``a``, last ``b``).
    max_late_s
        Latest arrival after ``t_from`` (s).

    Returns
    -------
    timelines, log
        One timeline per lookout; numbers for ``summary.json``.
    """
    lines = [_Timeline(t=[0.0], p=[np.asarray(q, float)]) for q in start]
    used = [False] * len(lines)
    log = {"visits": 0, "visits_dropped": 0, "visits_late": 0, "holding": 0, "late_max_s": 0.0}
    for v in sorted(visits, key=lambda v: (v.t_from, v.point)):
        goal = np.asarray(v.point, float)
        best = None
        for q, tl in enumerate(lines):
            if tl.holding or not used[q]:
                continue
            arrive = tl.free_at + float(np.linalg.norm(goal - tl.here)) / speed
            late = max(0.0, arrive - v.t_from)
            key = (late, arrive)
            if best is None or key < best[0]:
                best = (key, q)
        if (best is None or best[0][0] > 0) and not all(used):
            # a lookout not used yet starts at the visit (the mission places it there)
            q = used.index(False)
            used[q] = True
            lines[q] = _Timeline(t=[0.0], p=[goal.copy()])
            best = ((0.0, 0.0), q)
        if best is None or best[0][0] > max_late_s:
            log["visits_dropped"] += 1
            continue
        tl = lines[best[1]]
        path = route(tl.here, goal)
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        travel = float(seg.sum()) / speed
        depart = max(tl.free_at, v.t_from - travel)
        arrive = depart + travel
        if arrive - v.t_from > max_late_s:
            log["visits_dropped"] += 1
            continue
        if depart > tl.free_at:  # wait where it is
            tl.t.append(depart)
            tl.p.append(tl.here.copy())
        cum = depart + np.cumsum(seg) / speed
        for tt, pp in zip(cum, path[1:], strict=True):
            if tt > tl.t[-1]:
                tl.t.append(float(tt))
                tl.p.append(np.asarray(pp, float))
        tl.p[-1] = goal
        late = max(0.0, arrive - v.t_from)
        log["visits"] += 1
        log["visits_late"] += int(late > 0)
        log["late_max_s"] = max(log["late_max_s"], late)
        if math.isinf(v.t_to):
            tl.holding = True
            log["holding"] += 1
        elif v.t_to > tl.t[-1]:
            tl.t.append(float(v.t_to))
            tl.p.append(goal.copy())
    return lines, log


@dataclass
class LookoutSquad:
    """The lookouts of a fronts plan: timelines fixed before the mission.

    Parameters
    ----------
    start
        ``(k, 2)`` the lookouts' initial points.
    speed
        Reference speed (m/s).
    """

    start: Array
    speed: float
    lines: list[_Timeline] = field(default_factory=list)
    visits: list[Visit] = field(default_factory=list)
    log: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, float).reshape(-1, 2)
        self.lines = [_Timeline(t=[0.0], p=[q.copy()]) for q in self.start]

    def plan(self, visits: list[Visit], route: Callable[[Array, Array], Array]) -> None:
        """(Re)schedule the lookouts for ``visits`` (:func:`schedule`)."""
        self.visits = list(visits)
        self.lines, log = schedule(self.start, self.visits, self.speed, route)
        self.log = {**self.log, **log}

    def initial_points(self) -> Array:
        """``(k, 2)`` where the lookouts start (each at its first visit, once scheduled)."""
        return np.array([tl.p[0] for tl in self.lines]).reshape(-1, 2)

    def references(self, t: float) -> tuple[Array, Array]:
        """``(k, 2)`` points and velocities at ``t`` (velocity 0 while a lookout waits)."""
        k = len(self.lines)
        w = np.empty((k, 2))
        dw = np.zeros((k, 2))
        for q, tl in enumerate(self.lines):
            ts = tl.t
            if t >= ts[-1] or len(ts) == 1:
                w[q] = tl.p[-1]
                continue
            if t <= ts[0]:
                w[q] = tl.p[0]
                continue
            i = int(np.searchsorted(ts, t, side="right")) - 1
            span = ts[i + 1] - ts[i]
            u = (t - ts[i]) / span if span > 0 else 1.0
            a, b = tl.p[i], tl.p[i + 1]
            w[q] = a + u * (b - a)
            if span > 0:
                dw[q] = (b - a) / span
        return w, dw
