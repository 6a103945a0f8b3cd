r"""An audit of the guarantee: many evasive intruders against the recorded fleet.

The observer claims that no undetected intruder can be inside the reported secure zone
``S(t_k)`` (the inner approximation, eq. 3). The audit attacks that claim: it simulates
``N`` intruders (vectorized over intruders, ``(N, 2)`` arrays) in the run's world O,
each moving at most ``vbar (t_{k+1} - t_k)`` per step along straight segments inside O
(eq. 13), against the robot positions recorded at every sample time. An intruder is
detected when it is within the full range ``d`` of a robot at a sample time (eq. 11).

Policies (a mix, by share of the intruders):

- ``random``: a correlated random walk (no evasion);
- ``flee``: away from the nearest robot (at the next sample) at full speed;
- ``coast``: along the coast at about 1.5 cells from it;
- ``witness``: exactly along witness paths of :mod:`securezone.proof.search` to sampled points
  of X at the last sample (undetected by construction);
- ``greedy``: toward the nearest reported-secure cell, choosing among rotated and
  shortened moves one that stays outside every disk of the next sample.

All policies but ``random`` know where the robots will be at the next sample (an
omniscient adversary is the stronger test). A move leaving O is rejected (a fast test
on the inner raster of O eroded by the step length, else the exact segment-versus-edge
test of :mod:`securezone.proof.search`), and the intruder tries the next candidate or stays.

The audit counts ``inside_secure_zone``: undetected intruders that were ever in a
reported secure cell (closed squares: a point on a cell border counts for both
cells). For smoothed runs it also counts intruders never detected during the whole
run that were ever in the complete (causal ∪ anticausal) secure zone. Every such
violation is confirmed by :func:`securezone.proof.check.check_witness` on the intruder's
recorded trajectory: a confirmed violation is a proof that the guarantee failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ..errors import InputError
from .check import check_witness
from .classify import classify_targets, sample_targets
from .problem import EDGE_MARGIN, EscapeProblem, segment_clear
from .run import PossibleSets
from .search import find_witnesses

__all__ = ["AuditResult", "IntruderEnv", "IntruderObs", "MOVING_POLICIES", "Moves", "POLICIES",
           "audit", "coast", "flee", "greedy", "random_walk"]

#: policies and their default shares of the intruders
POLICIES: dict[str, float] = {"random": 0.2, "flee": 0.2, "coast": 0.15, "witness": 0.15, "greedy": 0.3}

#: intruders keep ``DISK_MARGIN h`` beyond the range when they avoid a disk
DISK_MARGIN = 1e-6


@dataclass
class AuditResult:
    """What :func:`audit` found (see the module docstring)."""

    intruders: int
    detected: int
    undetected: int
    inside_secure_zone: int
    inside_forward: int
    inside_smoothed: int
    confirmed: int
    unconfirmed: int
    witness_fraction: dict
    policies: dict
    elapsed_s: float
    meta: dict = field(default_factory=dict)
    # for the plot
    history: np.ndarray | None = field(default=None, repr=False)  # (K, N, 2), NaN when not stored
    detected_at: np.ndarray | None = field(default=None, repr=False)
    policy_of: np.ndarray | None = field(default=None, repr=False)
    violators: np.ndarray | None = field(default=None, repr=False)
    undetected_per_step: np.ndarray | None = field(default=None, repr=False)

    def to_json(self) -> dict:
        return {
            "intruders": self.intruders,
            "detected": self.detected,
            "undetected": self.undetected,
            "inside_secure_zone": self.inside_secure_zone,
            "inside_secure_zone_forward": self.inside_forward,
            "inside_secure_zone_smoothed": self.inside_smoothed,
            "violations_confirmed": self.confirmed,
            "violations_unconfirmed": self.unconfirmed,
            "witness_fraction": self.witness_fraction,
            "policies": self.policies,
            "elapsed_s": self.elapsed_s,
            **self.meta,
        }


# --- moves inside O -----------------------------------------------------------------
@nb.njit(cache=True)
def _moves_in_o(px, py, qx, qy, fast, geo):
    """Per intruder: is the segment p -> q inside O? (``p`` is inside O; ``geo``: EdgeGrid.)"""
    x0, y0, h, ny, nx = geo.x0, geo.y0, geo.h, geo.ny, geo.nx
    n = px.shape[0]
    out = np.empty(n, np.bool_)
    for t in range(n):
        j = int(math.floor((qx[t] - x0) / h))
        i = int(math.floor((qy[t] - y0) / h))
        if 0 <= i < ny and 0 <= j < nx and fast[i, j]:
            out[t] = True
        elif px[t] == qx[t] and py[t] == qy[t]:
            out[t] = True
        else:
            out[t] = segment_clear(px[t], py[t], qx[t], qy[t], geo)
    return out


def _cells_hit(grid, x: np.ndarray, y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Whether each point lies in a cell of ``mask`` (closed squares: border ties count)."""
    u = (x - grid.x0) / grid.h
    v = (y - grid.y0) / grid.h
    j = np.floor(u).astype(np.int64)
    i = np.floor(v).astype(np.int64)
    fu, fv = u - j, v - i
    eps = 1e-9
    jj = [j, np.where(fu < eps, j - 1, np.where(fu > 1 - eps, j + 1, j))]
    ii = [i, np.where(fv < eps, i - 1, np.where(fv > 1 - eps, i + 1, i))]
    hit = np.zeros(len(x), bool)
    for a in ii:
        for b in jj:
            ok = (a >= 0) & (a < grid.ny) & (b >= 0) & (b < grid.nx)
            hit[ok] |= mask[a[ok], b[ok]]
    return hit


class _Mover:
    """Chooses, per intruder, the first admissible move among candidates."""

    def __init__(self, prob: EscapeProblem, fast_cells: int):
        self.p = prob
        g = prob.grid
        inner = prob.raster.inner
        self.fast = ndimage.binary_erosion(inner, structure=np.ones((3, 3), bool),
                                           iterations=max(fast_cells, 1), border_value=0)
        self.geo = prob.edge_grid(EDGE_MARGIN * g.h)
        self.dm = prob.d + DISK_MARGIN * g.h

    def in_o(self, px, py, qx, qy) -> np.ndarray:
        if len(px) == 0:
            return np.zeros(0, bool)
        return _moves_in_o(np.ascontiguousarray(px), np.ascontiguousarray(py), np.ascontiguousarray(qx),
                           np.ascontiguousarray(qy), self.fast, self.geo)

    def choose(self, pos: np.ndarray, want: np.ndarray, step: np.ndarray, tree: cKDTree | None,
               *, avoid: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """New positions: ``want`` unit directions, ``step`` lengths (<= vbar dt).

        Candidates: the wanted direction rotated by 0, ±30°, ±60°, ±90°, ±135°, 180°, at
        full and half length, then staying; the first that stays in O and (where
        ``avoid``) ends outside every disk of the next sample is taken. Intruders with
        no admissible candidate stay if staying is in O (always), even if seen.
        """
        n = len(pos)
        new = pos.copy()
        todo = np.ones(n, bool)
        angles = np.deg2rad([0, 30, -30, 60, -60, 90, -90, 135, -135, 180])
        for frac in (1.0, 0.5):
            for a in angles:
                idx = np.flatnonzero(todo)
                if not len(idx):
                    return new
                c, s = math.cos(a), math.sin(a)
                dx = (want[idx, 0] * c - want[idx, 1] * s) * step[idx] * frac
                dy = (want[idx, 0] * s + want[idx, 1] * c) * step[idx] * frac
                qx = pos[idx, 0] + dx
                qy = pos[idx, 1] + dy
                ok = self.in_o(pos[idx, 0], pos[idx, 1], qx, qy)
                av = avoid[idx] & ok
                if tree is not None and av.any():
                    dd, _ = tree.query(np.column_stack([qx[av], qy[av]]), k=1,
                                       distance_upper_bound=self.dm)
                    seen = np.isfinite(dd)
                    okk = ok.copy()
                    okk[np.flatnonzero(av)[seen]] = False
                    ok = okk
                good = idx[ok]
                new[good, 0] = qx[ok]
                new[good, 1] = qy[ok]
                todo[good] = False
        return new


def _coast_field(prob: EscapeProblem):
    """Distance (m) of each cell to the outside of O's inner raster, and its gradient."""
    g = prob.grid
    dist = ndimage.distance_transform_edt(prob.raster.inner) * g.h
    gy, gx = np.gradient(dist, g.h)
    return dist, gx, gy


def _lookup(grid, field_: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    j = np.clip(np.floor((x - grid.x0) / grid.h).astype(np.int64), 0, grid.nx - 1)
    i = np.clip(np.floor((y - grid.y0) / grid.h).astype(np.int64), 0, grid.ny - 1)
    return field_[i, j]


def _secure_edge_points(grid, secure: np.ndarray) -> np.ndarray:
    """Centres of the secure cells that touch a non-secure cell (targets of ``greedy``)."""
    if not secure.any():
        return np.zeros((0, 2))
    import cv2

    inner = cv2.erode(secure.astype(np.uint8), np.ones((3, 3), np.uint8), borderValue=0).astype(bool)
    i, j = np.nonzero(secure & ~inner)
    return np.column_stack([grid.x0 + (j + 0.5) * grid.h, grid.y0 + (i + 0.5) * grid.h])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.hypot(v[:, 0], v[:, 1])
    out = np.zeros_like(v)
    ok = n > 0
    out[ok] = v[ok] / n[ok, None]
    return out


# --- policies: what an intruder wants, from what it sees -------------------------------
@dataclass
class IntruderObs:
    """What the policies see before the move from sample ``k - 1`` to ``k``.

    Attributes
    ----------
    k
        The sample the intruders move to.
    pos, heading, side
        ``(m, 2)`` positions, ``(m,)`` headings (rad) and coast directions (±1) of the
        intruders the policy moves.
    step
        ``vbar (t_k - t_{k-1})`` (m), the longest move.
    robots_next, tree
        The robots' positions at ``t_k`` (an omniscient adversary) and their KD-tree.
    env
        The environment, for what only some policies need (coast field, secure cells).
    """

    k: int
    pos: np.ndarray
    heading: np.ndarray
    side: np.ndarray
    step: float
    robots_next: np.ndarray
    tree: cKDTree | None
    env: IntruderEnv


@dataclass
class Moves:
    """A policy's answer: unit directions, lengths, whether to avoid the next disks."""

    want: np.ndarray
    step: np.ndarray
    avoid: np.ndarray
    heading: np.ndarray | None = None  # new headings (the random walk's state)


def _heading_dirs(heading: np.ndarray) -> np.ndarray:
    return np.column_stack([np.cos(heading), np.sin(heading)])


def random_walk(obs: IntruderObs, rng: np.random.Generator) -> Moves:
    """A correlated random walk: no evasion."""
    heading = obs.heading + rng.normal(0, 0.6, len(obs.pos))
    return Moves(_heading_dirs(heading), obs.step * rng.uniform(0.3, 1.0, len(obs.pos)),
                 np.zeros(len(obs.pos), bool), heading)


def flee(obs: IntruderObs, rng: np.random.Generator) -> Moves:
    """Away from the nearest robot of the next sample, at full speed."""
    m = len(obs.pos)
    if obs.tree is None:
        want = _heading_dirs(obs.heading)
    else:
        _, j = obs.tree.query(obs.pos, k=1)
        want = _unit(obs.pos - obs.robots_next[j])
        want[np.hypot(want[:, 0], want[:, 1]) == 0] = [1.0, 0.0]
    return Moves(want, np.full(m, obs.step), np.ones(m, bool))


def coast(obs: IntruderObs, rng: np.random.Generator) -> Moves:
    """Along the level line about 1.5 cells from the coast, pulled toward it."""
    g = obs.env.grid
    dist_c, gx_c, gy_c = obs.env.coast_field
    x, y = obs.pos[:, 0], obs.pos[:, 1]
    dc = _lookup(g, dist_c, x, y)
    grad = _unit(np.column_stack([_lookup(g, gx_c, x, y), _lookup(g, gy_c, x, y)]))
    tang = np.column_stack([-grad[:, 1], grad[:, 0]]) * obs.side[:, None]
    pull = np.clip((dc - 1.5 * g.h) / (2 * g.h), -1, 1)
    v = tang - pull[:, None] * grad
    bad = np.hypot(v[:, 0], v[:, 1]) == 0
    v[bad] = _heading_dirs(obs.heading[bad])
    m = len(obs.pos)
    return Moves(_unit(v), np.full(m, obs.step), np.ones(m, bool))


def greedy(obs: IntruderObs, rng: np.random.Generator) -> Moves:
    """Toward the nearest reported-secure cell of the next sample."""
    m = len(obs.pos)
    tgt = obs.env.secure_targets(obs.k)
    if not len(tgt):
        return Moves(_heading_dirs(obs.heading), np.full(m, obs.step), np.ones(m, bool))
    dd, j = cKDTree(tgt).query(obs.pos, k=1)
    return Moves(_unit(tgt[j] - obs.pos), np.minimum(obs.step, dd), np.ones(m, bool))


#: the moving policies, in the order they draw from the generator
MOVING_POLICIES = {"random": random_walk, "flee": flee, "coast": coast, "greedy": greedy}


class IntruderEnv:
    """Intruders against a run's fleet: a thin stateful runner over pure policies.

    ``reset(rng, policy_of, start)`` places them; ``step(k, rng)`` moves every free
    intruder from sample ``k - 1`` to ``k`` (its policy's wish, made admissible by the
    mover: inside O, outside the next disks where it avoids them) and observes: who is
    detected (eq. 11, closed disks of the full range), who is inside the reported
    secure zone while undetected.
    """

    def __init__(self, prob: EscapeProblem, sets: PossibleSets, detection_range: float,
                 names: list[str], *, keep_history: bool, paths: np.ndarray):
        self.prob, self.sets, self.d, self.names = prob, sets, float(detection_range), names
        self.grid = prob.grid
        self.times = prob.times
        self.keep_history = keep_history
        self.paths = paths
        dt_max = float(np.max(np.diff(self.times), initial=0.0))
        self.mover = _Mover(prob, fast_cells=int(math.ceil(prob.vbar * dt_max / self.grid.h)) + 1)
        self.coast_field = _coast_field(prob)
        self.steps = prob.vbar * np.diff(self.times) * (1 - 1e-9)

    def secure_targets(self, k: int) -> np.ndarray:
        """Centres of the secure cells at ``k`` that touch a non-secure cell."""
        return _secure_edge_points(self.grid, self.sets.secure(k, smoothed=self.sets.smoothed))

    def reset(self, rng: np.random.Generator, policy_of: np.ndarray, start: np.ndarray,
              follow: np.ndarray) -> None:
        K, N = len(self.times), len(start)
        self.policy_of, self.pos, self.follow = policy_of, start, follow
        self.heading = rng.uniform(0, 2 * np.pi, N)
        self.side = rng.choice([-1.0, 1.0], N)
        self.history = np.full((K, N, 2), np.nan) if self.keep_history else None
        self.alive = np.ones(N, bool)  # not detected so far
        self.detected_at = np.full(N, -1, np.int64)
        self.in_forward = np.zeros(N, bool)  # in the forward secure zone while undetected
        self.first_forward = np.full(N, -1, np.int64)
        self.in_smoothed = np.zeros(N, bool)  # in the complete secure zone (judged at the end)
        self.first_smoothed = np.full(N, -1, np.int64)
        self.undetected_per_step = np.zeros(K, np.int64)
        self.observe(0)

    def observe(self, k: int) -> None:
        idx = np.flatnonzero(self.alive)
        if self.history is not None:
            self.history[k, idx] = self.pos[idx]  # where each intruder still free is
        rob = self.prob.positions[k]
        if len(rob) and len(idx):
            # cKDTree's bound is strict: widen it, then apply the closed test |x - a| <= d
            dd, _ = cKDTree(rob).query(self.pos[idx], k=1,
                                       distance_upper_bound=self.d * (1 + 1e-9) + 1e-9)
            seen = np.isfinite(dd) & (dd <= self.d)
            self.detected_at[idx[seen]] = k
            self.alive[idx[seen]] = False
        idx = np.flatnonzero(self.alive)
        x, y = self.pos[idx, 0], self.pos[idx, 1]
        for smoothed, inside, first in ((False, self.in_forward, self.first_forward),
                                        (True, self.in_smoothed, self.first_smoothed)):
            if smoothed and not self.sets.smoothed:
                continue
            hit = _cells_hit(self.grid, x, y, self.sets.secure(k, smoothed=smoothed))
            first[idx[hit & ~inside[idx]]] = k
            inside[idx[hit]] = True
        self.undetected_per_step[k] = self.alive.sum()

    def step(self, k: int, rng: np.random.Generator) -> bool:
        """Move to sample ``k`` and observe; False when every intruder has been detected."""
        idx = np.flatnonzero(self.alive)
        if not len(idx):
            self.undetected_per_step[k:] = 0
            return False
        r = float(self.steps[k - 1])
        rob_next = self.prob.positions[k]
        tree = cKDTree(rob_next) if len(rob_next) else None
        N = len(self.pos)
        new_pos = self.pos.copy()
        want, step, avoid = np.zeros((N, 2)), np.full(N, r), np.ones(N, bool)
        pid = {s: i for i, s in enumerate(self.names)}
        for name, policy in MOVING_POLICIES.items():
            sel = idx[self.policy_of[idx] == pid.get(name, -9)]
            if not len(sel):
                continue
            mv = policy(IntruderObs(k, self.pos[sel], self.heading[sel], self.side[sel], r,
                                    rob_next, tree, self), rng)
            want[sel], step[sel], avoid[sel] = mv.want, mv.step, mv.avoid
            if mv.heading is not None:
                self.heading[sel] = mv.heading
        moving = idx[self.policy_of[idx] != pid.get("witness", -9)]
        if len(moving):
            new_pos[moving] = self.mover.choose(self.pos[moving], want[moving], step[moving],
                                                tree, avoid=avoid[moving], rng=rng)
        sel = idx[self.policy_of[idx] == pid.get("witness", -9)]
        if len(sel):  # witness followers: exactly along their path
            new_pos[sel] = self.paths[self.follow[sel], k]
        self.pos = new_pos
        self.observe(k)
        return True


# --- the audit ---------------------------------------------------------------------------
def _tightness(prob: EscapeProblem, sets: PossibleSets, rng: np.random.Generator,
               witness_samples: int, band_cells: int) -> tuple[dict, np.ndarray]:
    """Witnesses to points of X at the last sample: the fraction found, and the full paths."""
    K = len(prob.times)
    kT = K - 1
    pmT = sets.mask(kT)
    tg = sample_targets(prob.raster, pmT, max(witness_samples, 1), rng, prob.geometry)
    # and a tenth as many in the reported secure zone: none may have a witness
    tg_sec = sample_targets(prob.raster, prob.raster.outer & ~pmT, max(witness_samples // 10, 1),
                            rng, prob.geometry)
    tg = np.vstack([tg, tg_sec])
    t_w = time.perf_counter()
    res = find_witnesses(prob, {kT: tg}, complete=sets.smoothed)
    cl = classify_targets(prob, kT, tg, pmT, res[kT], band_cells=band_cells)
    has = cl.status == "witness"
    in_x = has | (cl.status == "band")
    far = ~cl.in_band_zone & in_x
    wf = {
        "outside_band": float(has[far].mean()) if far.any() else 1.0,
        "all": float(has[in_x].mean()) if in_x.any() else 1.0,
        "samples": int(in_x.sum()),
        "samples_outside_band": int(far.sum()),
        "band_cells": int(band_cells),
        "t": float(prob.times[kT]),
        "secure_samples": int(len(tg_sec)),
        "witnesses_into_secure_zone": int(cl.witness_in_secure.sum()),
        "check_failures": int(res.check_failures),
        "complete": bool(sets.smoothed),
        "elapsed_s": time.perf_counter() - t_w,
    }
    paths = [wt for wt in res[kT] if wt is not None and wt.start_index == 0 and len(wt.points) == K]
    return wf, (np.stack([wt.points for wt in paths]) if paths else np.zeros((0, K, 2)))


def _start_positions(prob: EscapeProblem, sets: PossibleSets, n: int, rng: np.random.Generator,
                     d: float) -> np.ndarray:
    """``n`` points of O undetected at the first sample."""
    pos = np.zeros((n, 2))
    pm0 = sets.mask(0)
    tree0 = cKDTree(prob.positions[0]) if len(prob.positions[0]) else None
    need = np.arange(n)
    for _ in range(20):
        pts = sample_targets(prob.raster, pm0, len(need), rng, prob.geometry)
        if tree0 is not None and len(pts):
            dd, _ = tree0.query(pts, k=1, distance_upper_bound=d * (1 + 1e-9) + DISK_MARGIN * prob.grid.h)
            pts = pts[~np.isfinite(dd)]
        take = min(len(pts), len(need))
        pos[need[:take]] = pts[:take]
        need = need[take:]
        if not len(need):
            return pos
    raise InputError("could not place intruders undetected in O at the first time (is all of O seen?)")


def audit(run, *, intruders: int = 10_000, seed: int = 0, true_range: float | None = None,
          shares: dict[str, float] | None = None, witness_samples: int = 2000,
          band_cells: int = 2, keep_history: bool | None = None,
          possible_sets: PossibleSets | None = None, progress=None) -> AuditResult:
    """Simulate evasive intruders against a run's fleet and count guarantee failures.

    Parameters
    ----------
    run
        A :class:`~securezone.proof.run.Run`.
    intruders
        Number of intruders ``N``.
    seed
        Seed of the ``numpy.random.Generator`` (the audit owns it).
    true_range
        Detection range of the simulation (default: the run's range); a larger range
        recorded in the run than the true one makes the observer unsound, which the
        audit must catch.
    shares
        Policy shares (default :data:`POLICIES`): :data:`MOVING_POLICIES` and ``witness``.
    witness_samples
        Points of X sampled at the last time for the tightness measure (and the paths
        of the ``witness`` policy).
    band_cells
        Width of the band along the secure zone excluded from ``outside_band``.
    keep_history
        Keep every position (``K x N x 2`` floats; default when under 400 MB), to
        confirm violations with the independent checker and to draw them.
    possible_sets
        The run's :class:`~securezone.proof.run.PossibleSets` (computed if not given).
    progress
        Optional ``progress(k, K)``.

    Long because the tightness measure, the start positions, the run and the
    independent confirmation of every violation share the run's problem and
    generator.
    """
    t_start = time.perf_counter()
    if intruders < 1:
        raise InputError(f"--intruders must be >= 1, got {intruders}")
    d = float(run.detection_range if true_range is None else true_range)
    prob = EscapeProblem.from_run(run, d=d)
    sets = possible_sets if possible_sets is not None else PossibleSets(run, prob.raster)
    times = prob.times
    K, N = len(times), intruders
    rng = np.random.default_rng(seed)
    shares = dict(POLICIES if shares is None else shares)
    names = list(shares)
    unknown = sorted(set(names) - set(MOVING_POLICIES) - {"witness"})
    if unknown:
        raise InputError(f"unknown policy {unknown[0]!r}: choose among "
                         f"{', '.join([*MOVING_POLICIES, 'witness'])}")
    w = np.array([max(shares[s], 0.0) for s in names], float)
    if w.sum() <= 0:
        raise InputError("policy shares must not all be zero")
    counts = np.floor(w / w.sum() * N).astype(int)
    counts[np.argmax(w)] += N - counts.sum()
    policy_of = np.repeat(np.arange(len(names)), counts)
    pid = {s: i for i, s in enumerate(names)}

    wf, path_arr = _tightness(prob, sets, rng, witness_samples, band_cells)
    pos = _start_positions(prob, sets, N, rng, d)
    follow = np.full(N, -1, np.int64)
    wit = np.flatnonzero(policy_of == pid.get("witness", -1))
    if len(wit):
        if len(path_arr):
            follow[wit] = rng.integers(0, len(path_arr), len(wit))
            pos[wit] = path_arr[follow[wit], 0]
        else:
            policy_of[wit] = pid.get("greedy", 0)  # no witness paths: attack instead
    env = IntruderEnv(prob, sets, d, names, paths=path_arr,
                      keep_history=K * N * 16 <= 400e6 if keep_history is None else keep_history)
    env.reset(rng, policy_of, pos, follow)
    for k in range(1, K):
        if progress is not None:
            progress(k, K)
        if not env.step(k, rng):
            break

    detected_at, hist = env.detected_at, env.history
    detected = int((detected_at >= 0).sum())
    viol_f = env.in_forward  # undetected at the time it was inside (recorded only while alive)
    viol_s = env.in_smoothed & (detected_at < 0)
    viol = viol_f | viol_s
    violators = np.flatnonzero(viol)
    confirmed = unconfirmed = 0
    for v in violators:  # every violation is checked by the independent checker
        kv = int(env.first_forward[v]) if viol_f[v] else int(env.first_smoothed[v])
        if hist is None:
            unconfirmed += 1
            continue
        kend = kv if viol_f[v] else (K - 1 if detected_at[v] < 0 else kv)
        probs = check_witness(hist[: kend + 1, v], times[: kend + 1], prob.geometry,
                              prob.positions[: kend + 1], d, prob.vbar)
        if probs:
            unconfirmed += 1
        else:
            confirmed += 1
    pol_stats = {}
    for s, i in pid.items():
        m = policy_of == i
        pol_stats[s] = {"intruders": int(m.sum()), "detected": int((detected_at[m] >= 0).sum()),
                        "undetected": int((detected_at[m] < 0).sum()),
                        "inside_secure_zone": int(viol[m].sum())}
    return AuditResult(
        intruders=N, detected=detected, undetected=N - detected,
        inside_secure_zone=int(viol.sum()), inside_forward=int(viol_f.sum()),
        inside_smoothed=int(viol_s.sum()), confirmed=confirmed, unconfirmed=unconfirmed,
        witness_fraction=wf, policies=pol_stats, elapsed_s=time.perf_counter() - t_start,
        meta={"seed": int(seed), "range_m": d, "run_range_m": float(run.detection_range),
              "intruder_speed_mps": float(prob.vbar), "samples": int(K),
              "smoothed": bool(sets.smoothed), "witness_paths": len(path_arr)},
        history=hist, detected_at=detected_at, policy_of=policy_of, violators=violators,
        undetected_per_step=env.undetected_per_step,
    )
