r"""Witness paths for the escape problem (the dual of the secure zone, paper section 5).

The observer of eq. (2) claims that no intruder can be in the secure zone
``S(t) = O \ X(t)``. The dual claim, *tightness*, is that every point outside ``S``
can really be reached. A **witness** for a point ``p`` at sample ``k_T`` is a sampled
intruder trajectory ``q_0, ..., q_{k_T} = p`` (one vertex per sample time) with

- ``|q_{k+1} - q_k| <= vbar (t_{k+1} - t_k)`` (eq. 13 with ``F = D(0, vbar)``), the true
  ``vbar``, not the observer's safe-side speed;
- every segment ``[q_k, q_{k+1}]`` inside the closed world O (exact vector geometry);
- every ``q_k`` strictly farther than the full range ``d`` from every robot position
  recorded at ``t_k`` (eq. 11: ``g_a(x) = |x - a| \notin [0, d]``).

A witness proves ``p \in X(t_{k_T})`` for the continuous problem, so no correct
observer may report ``p`` secure; a point that the raster calls possible but that has
no witness lies in the **uncertainty band** between the guaranteed answer and the truth.

How witnesses are found
-----------------------
:class:`WitnessSearch` builds an inner approximation of the true ``X(t_k)`` made of
*realized* points, each with an explicit trajectory, forward in time. Every cell ``c``
of the grid keeps at most one **anchor** ``A_k(c)``: a realized point near the cell's
*home* ``h(c)`` (its centre, or a point of ``c ∩ O`` away from the coast), at most
``cap = vbar dt + 2 h`` from it. One step, for each cell that can change:

1. candidates are the anchors of the cells within ``m`` cells (its own first), each
   moved straight toward ``h(c)`` by ``vbar dt`` (or onto ``h(c)`` when nearer);
2. a candidate ending inside a detection disk at ``t_{k+1}`` is pulled back along its
   ray to just outside the disk (only sample times are observed, so jumping over a
   disk between samples is allowed, as in eq. 2); one whose segment would leave O
   (tested against the polygon's edges, not the raster) is shortened, down to staying;
3. the cell keeps the valid candidate nearest to ``h(c)`` (candidates are tried best
   first by their distance ignoring disks and coast, at most ``max_eval`` of them).

The move toward ``h(c)`` shortens ``|A - h(c)|`` by exactly ``vbar dt``, which is what the
dilation of eq. (2) does to the distance to X, so the realized front advances at the
true speed for any ``vbar dt`` (0.1 cell or 3.7 cells) and the lag does not pile up
with the number of steps; the candidates from neighbours are the Lipschitz relaxation
``|A(c') - h(c)| <= |A(c') - h(c')| + |h(c') - h(c)|``. Only cells near robots and near
anchors that moved are visited, so a step costs what the front costs.

A target ``p`` at ``k_T`` is reached from an anchor of a nearby cell at ``k_T - j``
(``j = 1, 2, ...``) by a straight, constant-speed final approach whose intermediate
vertices are checked against the disks. Parents are stored sparsely (only where a cell
took a neighbour's anchor); a path is traced back through them and its vertices are
recomputed forward with the same arithmetic. The possible sets stored by the observer
are *not* used to build witnesses: they only classify the points without one (secure
or uncertainty band), so a witness into the reported secure zone is a counterexample to
the guarantee, not an artefact. Every returned path is checked by :func:`check_witness`,
written from the definition above with shapely, independently of the search.

With the smoother (section 4.2), the complete possible set is ``X_f ∩ X_b``; a
*complete* witness also continues from ``p`` undetected to the last sample: the same
search run on reversed time gives the continuation.
"""


from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..world.buckets import bucket_points
from .check import check_witness
from .kernels import (
    Anchors,
    Changes,
    Robots,
    Seeds,
    apply_moves,
    in_any_disk,
    init_anchors,
    mark_cells,
    mark_near_robots,
    query_targets,
    replay_chains,
    search_step,
)
from .problem import (
    DISK_MARGIN,
    EDGE_MARGIN,
    PULL_BACK,
    EdgeGrid,
    EscapeProblem,
    edge_clearances,
)


# =====================================================================================
# The search
# =====================================================================================
@dataclass
class Witness:
    """An undetected intruder trajectory, one vertex per sample time.

    Attributes
    ----------
    points
        ``(n, 2)`` vertices (metric frame).
    times
        ``(n,)`` their sample times.
    start_index
        Index (in the run's times) of the first vertex: 0, or the sample at which the
        intruder entered through the open boundary.
    entry
        ``"initial"`` (in O at the first time) or ``"mouth"`` (entered through the mouth).
    """

    points: np.ndarray
    times: np.ndarray
    start_index: int = 0
    entry: str = "initial"


class WitnessSearch:
    """Forward search of realized points (see the module docstring).

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    m
        Neighbourhood radius (cells) of the candidates; default ``ceil(vbar dt / h) + 1``.
    cap_cells
        Anchors are kept up to ``vbar dt + cap_cells h`` from their cell's home.
    max_eval
        Most neighbour candidates fully evaluated per cell and step.
    """

    def __init__(self, problem: EscapeProblem, *, m: int | None = None, cap_cells: float = 2.0,
                 max_eval: int = 4):
        self.p = problem
        self.max_eval = int(max_eval)
        self.m_fixed = m
        self.cap_cells = float(cap_cells)
        g = problem.grid
        d = problem.d
        self.dm = d * (1 + 1e-9) + DISK_MARGIN * g.h
        rows = [np.asarray(p, float).reshape(-1, 2) for p in problem.positions]
        self.off = np.zeros(len(rows) + 1, np.int64)
        np.cumsum([len(r) for r in rows], out=self.off[1:])
        allp = np.concatenate(rows) if len(rows) else np.zeros((0, 2))
        self.rx = np.ascontiguousarray(allp[:, 0])
        self.ry = np.ascontiguousarray(allp[:, 1])
        W = g.nx * g.h
        Hh = g.ny * g.h
        bs = max(self.dm, g.h, math.sqrt(W * Hh / 4096.0)) * (1 + 1e-9)
        self.bs = bs
        self.bx0 = g.x0 - bs
        self.by0 = g.y0 - bs
        self.nbx = int(math.ceil(W / bs)) + 3
        self.nby = int(math.ceil(Hh / bs)) + 3
        steps = len(self.off) - 1
        nb_ = self.nbx * self.nby
        self.order, start = bucket_points(self.rx, self.ry, self.bx0, self.by0, bs, self.nbx,
                                          self.nby, group=np.repeat(np.arange(steps), np.diff(self.off)),
                                          ngroups=steps)
        # (K, nb + 1): the buckets of step k, and the end of its last one
        self.bstart = start[np.arange(steps)[:, None] * nb_ + np.arange(nb_ + 1)[None, :]]
        times = problem.times
        self.r = problem.vbar * (times[1:] - times[:-1])  # r[k]: reach of step k -> k+1
        # open boundary: seed points just inside O along the mouth
        self.seed_cell = np.zeros(0, np.int64)
        self.seed_x = np.zeros(0)
        self.seed_y = np.zeros(0)
        if problem.mouth is not None:
            self._seeds(problem.mouth)
        self.records: list[tuple[np.ndarray, np.ndarray]] = []
        self.x_init: np.ndarray | None = None
        self.y_init: np.ndarray | None = None
        self.stats: dict = {}

    # -- setup -------------------------------------------------------------------
    def _seeds(self, mouth: BaseGeometry) -> None:
        g = self.p.grid
        n = max(int(math.ceil(mouth.length / (g.h / 2))), 2)
        pts = shapely.get_coordinates(shapely.line_interpolate_point(mouth, np.linspace(0, mouth.length, n)))
        # nudge each point into O along the normal of the line
        nxt = shapely.get_coordinates(shapely.line_interpolate_point(
            mouth, np.clip(np.linspace(0, mouth.length, n) + 1e-3 * g.h, 0, mouth.length)))
        prv = shapely.get_coordinates(shapely.line_interpolate_point(
            mouth, np.clip(np.linspace(0, mouth.length, n) - 1e-3 * g.h, 0, mouth.length)))
        tx, ty = nxt[:, 0] - prv[:, 0], nxt[:, 1] - prv[:, 1]
        tl = np.maximum(np.hypot(tx, ty), 1e-300)
        nxv, nyv = -ty / tl, tx / tl
        eps = 1e-3 * g.h
        ei = self.p.edges
        keep_x, keep_y = [], []
        for sgn in (1.0, -1.0):
            qx = pts[:, 0] + sgn * eps * nxv
            qy = pts[:, 1] + sgn * eps * nyv
            ok = shapely.contains_xy(self.p.geometry, qx, qy)
            cl = edge_clearances(qx, qy, g.x0, g.y0, g.h, g.ny, g.nx, ei.start, ei.ids, ei.edges)
            ok &= cl > 2 * EDGE_MARGIN * g.h
            keep_x.append(qx[ok])
            keep_y.append(qy[ok])
        sx = np.concatenate(keep_x)
        sy = np.concatenate(keep_y)
        ci, cj = g.cell_of(sx, sy)
        cell = ci * g.nx + cj
        o = np.argsort(cell, kind="stable")
        self.seed_cell, self.seed_x, self.seed_y = cell[o].astype(np.int64), sx[o], sy[o]

    def _m(self, k: int) -> int:
        if self.m_fixed is not None:
            return int(self.m_fixed)
        r = self.r[k] if 0 <= k < len(self.r) else 0.0
        return int(math.ceil(r / self.p.grid.h)) + 1

    def _cap(self, k: int) -> float:
        r = self.r[k] if 0 <= k < len(self.r) else 0.0
        return r + self.cap_cells * self.p.grid.h

    def _geo_args(self) -> tuple[EdgeGrid, float]:
        """The edges of O for the kernels, and the pull-back step outside a disk."""
        h = self.p.grid.h
        return self.p.edge_grid(EDGE_MARGIN * h), PULL_BACK * h

    def _robot_args(self) -> Robots:
        return Robots(self.rx, self.ry, self.order, self.bstart, float(self.bx0), float(self.by0),
                      float(self.bs), int(self.nbx), int(self.nby), float(self.dm * self.dm))

    # -- the forward pass ----------------------------------------------------------
    def run(self, queries: dict[int, np.ndarray], *,
            keep: int | None = None) -> dict[int, list[Witness | None]]:
        """Run the search up to the last queried sample; answer the queries.

        Parameters
        ----------
        queries
            ``{k: (n, 2) targets}`` (metric frame), sample index to targets.
        keep
            How many past states to keep for the final approach (default: enough for
            ``2.5 h`` at the smallest recent ``vbar dt``, at most 64).

        Returns
        -------
        dict
            ``{k: [Witness or None per target]}``.

        Long because the forward pass, the saved states the queries need and the answers share the step loop.
        """
        p = self.p
        g = p.grid
        K = len(p.times)
        ks = sorted(int(k) for k in queries)
        for k in ks:
            if not 0 <= k < K:
                raise InputError(f"sample index {k} out of range 0..{K - 1}")
        if not ks:
            return {}
        kmax = ks[-1]
        hx, hy = p.homes
        n = g.ny * g.nx
        ax = np.zeros(n)
        ay = np.zeros(n)
        valid = np.zeros(n, bool)
        anchors = Anchors(ax, ay, valid)
        rob = self._robot_args()
        geo, delta = self._geo_args()
        x0, y0, h = geo.x0, geo.y0, geo.h
        init_anchors(hx, hy, anchors, 0, rob)
        # adopt neighbours' points inside the disks of t0 (no move: r = 0)
        stamp = np.zeros(n, np.int32)
        proc = np.empty(n, np.int64)
        nxt = np.empty(n, np.int64)
        out_c = np.empty(n, np.int64)
        out_x = np.empty(n)
        out_y = np.empty(n)
        out_v = np.empty(n, np.bool_)
        out_p = np.empty(n, np.int64)
        out = Changes(out_c, out_x, out_y, out_v, out_p)
        no_seeds = Seeds(np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        seeds = Seeds(self.seed_cell, self.seed_x, self.seed_y)
        rec_c = np.empty(n, np.int64)
        rec_p = np.empty(n, np.int64)
        cap0 = self.cap_cells * h + (self.r[0] if len(self.r) else 0.0)
        m0 = int(math.ceil(cap0 / h)) + 1
        mark = 1
        nproc = mark_near_robots(0, self.off, self.rx, self.ry, p.d + cap0 + 2 * h, x0, y0, h, g.ny, g.nx,
                             hx, stamp, mark, proc, 0)
        nout = search_step(proc, nproc, anchors, hx, hy, m0, 0.0, cap0, 0, rob, geo, delta,
                           no_seeds, self.max_eval, out)
        mark += 1
        nnext, _ = apply_moves(nout, out, anchors, hx, g.ny, g.nx, self._m(0), stamp, mark, nxt, 0,
                               rec_c, rec_p)
        # entry cells (open boundary) are visited at every step
        seed_cells = np.unique(self.seed_cell)
        self.x_init = ax.copy()
        self.y_init = ay.copy()
        self.records = [(np.zeros(0, np.int64), np.zeros(0, np.int64))]
        # past states that the final approach of each query needs
        need: dict[int, int] = {}
        for kq in ks:
            if keep is not None:
                J = int(keep)
            else:
                rmin = float(np.min(self.r[max(kq - 64, 0):kq])) if kq > 0 else 0.0
                J = 64 if rmin <= 0 else min(int(math.ceil(2.5 * h / rmin)) + 1, 64)
            J = max(1, min(J, kq, int(1.5e9 // (17 * n))))
            need[kq] = J
        saved: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

        def _save(k: int) -> None:
            if any(kq - J <= k < kq for kq, J in need.items()):
                saved[k] = (ax.copy(), ay.copy(), valid.copy())
            later = [kq - J for kq, J in need.items() if kq > k]
            lo = min(later) if later else k + 1
            for kk in [kk for kk in saved if kk < lo]:
                del saved[kk]

        answers: dict[int, list[Witness | None]] = {}
        if 0 in queries:
            answers[0] = self._answer(0, np.asarray(queries[0], float).reshape(-1, 2), saved)
        _save(0)
        visited = 0
        for k in range(1, kmax + 1):
            # visit: the cells marked by the last step's changes (stamped ``mark``), the
            # cells near the robots of k - 1 and k, and the entry cells
            proc, nxt = nxt, proc
            nproc = nnext
            cap = self._cap(k - 1)
            rad = p.d + cap + 2 * h
            nproc = mark_near_robots(k, self.off, self.rx, self.ry, rad, x0, y0, h, g.ny, g.nx, hx,
                                 stamp, mark, proc, nproc)
            nproc = mark_near_robots(k - 1, self.off, self.rx, self.ry, rad, x0, y0, h, g.ny, g.nx, hx,
                                 stamp, mark, proc, nproc)
            if len(seed_cells):
                nproc = mark_cells(seed_cells, hx, stamp, mark, proc, nproc)
            visited += nproc
            nout = search_step(proc, nproc, anchors, hx, hy, self._m(k - 1), float(self.r[k - 1]),
                               cap, k, rob, geo, delta, seeds, self.max_eval, out)
            mark += 1
            nnext, nrec = apply_moves(nout, out, anchors, hx, g.ny, g.nx, self._m(k), stamp, mark,
                                      nxt, 0, rec_c, rec_p)
            o = np.argsort(rec_c[:nrec], kind="stable")
            self.records.append((rec_c[:nrec][o], rec_p[:nrec][o]))
            if k in queries:
                answers[k] = self._answer(k, np.asarray(queries[k], float).reshape(-1, 2), saved)
            _save(k)
        self.stats = {"visited_cells": int(visited), "steps": kmax,
                      "records": int(sum(len(c) for c, _ in self.records))}
        return answers

    # -- answering ----------------------------------------------------------------
    def _answer(self, kq: int, targets: np.ndarray, saved) -> list[Witness | None]:
        p = self.p
        nt = len(targets)
        res: list[Witness | None] = [None] * nt
        if nt == 0:
            return res
        inside = shapely.contains_xy(p.geometry, targets[:, 0], targets[:, 1])
        rob = self._robot_args()
        geo, _ = self._geo_args()
        if kq == 0:
            # any point of O outside the disks of t0 is its own witness
            for t in range(nt):
                if inside[t] and in_any_disk(targets[t, 0], targets[t, 1], 0, rob) < 0:
                    res[t] = Witness(points=targets[t:t + 1].copy(), times=p.times[:1].copy())
            return res
        J = 0
        while kq - 1 - J >= 0 and (kq - 1 - J) in saved:
            J += 1
        J = max(J, 1)
        sx = np.stack([saved[kq - 1 - s][0] for s in range(J)])
        sy = np.stack([saved[kq - 1 - s][1] for s in range(J)])
        sv = np.stack([saved[kq - 1 - s][2] for s in range(J)])
        reach = np.zeros(J + 1)
        for j in range(1, J + 1):
            reach[j] = reach[j - 1] + self.r[kq - j]
        cell = np.full(nt, -1, np.int64)
        jj = np.zeros(nt, np.int64)
        tx = np.ascontiguousarray(targets[:, 0])
        ty = np.ascontiguousarray(targets[:, 1])
        sel = np.flatnonzero(inside)
        if len(sel):
            c_sel = np.empty(len(sel), np.int64)
            j_sel = np.empty(len(sel), np.int64)
            query_targets(np.ascontiguousarray(tx[sel]), np.ascontiguousarray(ty[sel]), kq, J, sx, sy,
                          sv, reach, rob, geo, c_sel, j_sel)
            cell[sel] = c_sel
            jj[sel] = j_sel
        found = np.flatnonzero(cell >= 0)
        if not len(found):
            return res
        paths = self.trace(cell[found], kq - jj[found])
        for q, t in enumerate(found):
            pts, k0, entry = paths[q]
            if pts is None:
                continue
            j = int(jj[t])
            A = pts[-1]
            tail = []
            for gidx in range(1, j):
                f = 1.0 - (reach[j - gidx] / reach[j] if reach[j] > 0 else 1.0)
                tail.append(A + (targets[t] - A) * f)
            tail.append(targets[t].copy())
            allp = np.vstack([pts, np.asarray(tail)])
            res[t] = Witness(points=allp, times=p.times[k0:kq + 1].copy(), start_index=k0, entry=entry)
        return res

    def trace(self, cells: np.ndarray, ks: np.ndarray) -> list[tuple[np.ndarray | None, int, str]]:
        """Trace anchors ``(cell, step)`` back to their start; recompute their vertices.

        Returns, per anchor, ``(points (ks - k0 + 1, 2), k0, entry)`` (points None if the
        recomputation failed).
        """
        p = self.p
        cells = np.asarray(cells, np.int64)
        ks = np.asarray(ks, np.int64)
        nt = len(cells)
        if nt == 0:
            return []
        K = int(ks.max()) + 1
        chains = np.full((nt, K), -1, np.int64)
        cur = cells.copy()
        active = np.ones(nt, bool)
        start_k = np.zeros(nt, np.int64)
        entry_seed = np.full(nt, -1, np.int64)
        for k in range(K - 1, -1, -1):
            at = active & (ks >= k)
            here = np.flatnonzero(at)
            chains[here, k] = cur[here]
            if k == 0:
                break
            rc, rp = self.records[k]
            if len(rc) and len(here):
                pos = np.searchsorted(rc, cur[here])
                pos = np.minimum(pos, len(rc) - 1)
                hit = rc[pos] == cur[here]
                par = np.where(hit, rp[pos], cur[here])
                ent = par <= -2
                if ent.any():
                    e = here[ent]
                    start_k[e] = k
                    entry_seed[e] = -2 - par[ent]
                    active[e] = False
                cur[here[~ent]] = par[~ent]
        xs = np.empty(nt)
        ys = np.empty(nt)
        for t in range(nt):
            if entry_seed[t] >= 0:
                xs[t] = self.seed_x[entry_seed[t]]
                ys[t] = self.seed_y[entry_seed[t]]
            else:
                c0 = chains[t, 0]
                xs[t] = self.x_init[c0]
                ys[t] = self.y_init[c0]
        for t in range(nt):
            chains[t, ks[t] + 1:] = -1
        hx, hy = p.homes
        rob = self._robot_args()
        geo, delta = self._geo_args()
        out_x = np.zeros((nt, K))
        out_y = np.zeros((nt, K))
        ok = np.zeros(nt, np.bool_)
        reach1 = np.ascontiguousarray(self.r[:max(K - 1, 1)]) if len(self.r) else np.zeros(1)
        replay_chains(chains, start_k, xs, ys, hx, hy, reach1, rob, geo, delta, out_x, out_y, ok)
        out = []
        for t in range(nt):
            if not ok[t]:
                out.append((None, int(start_k[t]), "initial"))
                continue
            k0 = int(start_k[t])
            pts = np.column_stack([out_x[t, k0:ks[t] + 1], out_y[t, k0:ks[t] + 1]])
            out.append((pts, k0, "mouth" if entry_seed[t] >= 0 else "initial"))
        return out


# =====================================================================================
# Front ends: witnesses, classification, tightness
# =====================================================================================
@dataclass
class WitnessResult:
    """Answers of :func:`find_witnesses`.

    Attributes
    ----------
    witnesses
        ``{k: [Witness or None per target]}``.
    check_failures
        Paths the search produced that :func:`check_witness` rejected (dropped from
        ``witnesses``); non-zero means a bug of the search, never a weaker claim.
    problems
        The checker's messages for those paths.
    """

    witnesses: dict[int, list[Witness | None]]
    check_failures: int = 0
    problems: list[str] = field(default_factory=list)

    def __getitem__(self, k: int) -> list[Witness | None]:
        return self.witnesses[k]


def find_witnesses(problem: EscapeProblem, queries: dict[int, np.ndarray], *,
                   complete: bool = False, check: bool = True) -> WitnessResult:
    """Witnesses for targets at sample indices (``{k: (n, 2)}``, metric frame).

    Parameters
    ----------
    problem
        :class:`EscapeProblem`.
    queries
        Sample index to targets.
    complete
        Also require an undetected continuation from the target to the last sample
        (the smoother's sense of "possible", section 4.2); the returned path then
        runs to the last sample time (or to an exit through the open boundary).
    check
        Run :func:`check_witness` on every path; paths that fail are dropped and
        counted in :attr:`WitnessResult.check_failures`.
    """
    queries = {int(k): np.asarray(v, float).reshape(-1, 2) for k, v in queries.items()}
    ans = WitnessSearch(problem).run(queries)
    if complete:
        K = len(problem.times)
        rev = WitnessSearch(problem.reversed())
        rans = rev.run({K - 1 - k: v for k, v in queries.items()})
        for k in list(ans):
            merged: list[Witness | None] = []
            for w, b in zip(ans[k], rans[K - 1 - k], strict=True):
                if w is None or b is None:
                    merged.append(None)
                    continue
                tail = b.points[::-1]  # from the target at k onward (an exit through the
                pts = np.vstack([w.points, tail[1:]])  # mouth ends it early)
                times = np.concatenate([w.times, problem.times[k + 1:k + len(tail)]])
                merged.append(Witness(points=pts, times=times, start_index=w.start_index,
                                      entry=w.entry))
            ans[k] = merged
    res = WitnessResult(witnesses=ans)
    if check:
        for k, lst in ans.items():
            for i, w in enumerate(lst):
                if w is None:
                    continue
                probs = check_path(problem, w, target=queries[k][i])
                if probs:
                    res.check_failures += 1
                    res.problems.extend(probs[:3])
                    lst[i] = None
    return res


def check_path(problem: EscapeProblem, w: Witness, *, target=None) -> list[str]:
    """:func:`check_witness` on a :class:`Witness` of ``problem``.

    Also checks that the path passes through ``target`` (the last vertex of a forward
    witness, an inner one of a complete witness), and that a path entering through the
    open boundary starts within ``vbar dt`` of the mouth.

    Returns
    -------
    list of str
        The problems found; empty when the path is a witness.
    """
    k0 = w.start_index
    pos = problem.positions[k0:k0 + len(w.points)]
    probs = check_witness(w.points, w.times, problem.geometry, pos, problem.d, problem.vbar)
    if target is not None:
        # the target is one of the vertices (the last for forward witnesses)
        tx, ty = float(target[0]), float(target[1])
        if not np.any((w.points[:, 0] == tx) & (w.points[:, 1] == ty)):
            probs.append("the path does not pass through the target")
    if w.entry == "mouth":
        if problem.mouth is None:
            probs.append("enters through a mouth but the problem has no open boundary")
        elif k0 > 0:
            dt = problem.times[k0] - problem.times[k0 - 1]
            if not problem.mouth.distance(shapely.Point(w.points[0])) <= problem.vbar * dt:
                probs.append("the entry point is farther from the mouth than vbar*dt")
    elif k0 != 0:
        probs.append("a path that does not enter through the mouth must start at the first time")
    return probs


