"""Robot-track scenarios for the oracle tests and ``benchmarks/accuracy.py``.

Each scenario is a world O (an irregular polygon with an island, never aligned with
the grid), a cell size ``h``, a detection range ``d``, an intruder speed ``vbar`` and the
robots' positions at each sample time. ``c`` is ``vbar·dt`` in cells (``dt = 1`` s unless
the scenario has irregular times). Only numpy and shapely are used.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

H = 2.0  #: cell side (m) of every scenario; deliberately not 1


@dataclass(frozen=True)
class Scenario:
    """Robot tracks in a world.

    Attributes
    ----------
    name
        Short name.
    world
        O, metric (m).
    h, d, vbar
        Cell side (m), detection range (m), intruder speed bound (m/s).
    times
        Sample times (s), strictly increasing.
    positions
        One ``(n_k, 2)`` array per sample time (``n_k`` may be 0).
    """

    name: str
    world: BaseGeometry
    h: float
    d: float
    vbar: float
    times: np.ndarray
    positions: tuple[np.ndarray, ...]

    @property
    def steps(self) -> int:
        return len(self.times)

    def vbar_dt_cells(self) -> tuple[float, float]:
        """Smallest and largest ``vbar·dt`` over the steps, in cells."""
        r = self.vbar * np.diff(self.times) / self.h
        return float(r.min()), float(r.max())

    def label(self) -> str:
        lo, hi = self.vbar_dt_cells()
        return f"{lo:g}" if math.isclose(lo, hi, rel_tol=1e-9) else f"{lo:.2g}-{hi:.2g}"


def bay(nx: int, ny: int, h: float = H, island: tuple[float, float, float] | None = None):
    """An irregular 'bay' of about ``nx x ny`` cells with an optional island.

    ``island = (u, v, radius)`` in fractions of the width (``u``, ``radius``) and height.
    """
    w, hh = nx * h, ny * h
    ring = [
        (0.03, 0.04), (0.31, 0.02), (0.55, 0.011), (0.97, 0.063), (0.993, 0.38),
        (0.985, 0.62), (0.931, 0.971), (0.71, 0.953), (0.41, 0.991), (0.021, 0.934),
        (0.05, 0.71), (0.11, 0.66), (0.061, 0.52), (0.017, 0.31),
    ]
    outer = shapely.Polygon([(u * w + 0.137 * h, v * hh + 0.071 * h) for u, v in ring])
    if island is None:
        return outer
    u, v, r = island
    ang = np.linspace(0, 2 * np.pi, 9)[:-1] + 0.3
    rad = r * w * np.array([1.0, 0.8, 1.1, 0.9, 1.0, 0.7, 1.2, 0.85])
    hole = shapely.Polygon(np.column_stack([u * w + rad * np.cos(ang), v * hh + rad * np.sin(ang)]))
    return outer.difference(hole)


def _regular(c: float, steps: int, h: float = H) -> tuple[float, np.ndarray]:
    """``vbar`` and times for ``dt = 1`` s and ``vbar·dt = c`` cells."""
    return c * h, np.arange(steps, dtype=float)


# --- the scenarios ------------------------------------------------------------------
def static(c: float, steps: int = 60) -> Scenario:
    """One robot standing still, its disk clipped by an island."""
    h = H
    vbar, times = _regular(c, steps)
    world = bay(80, 80, island=(0.62, 0.55, 0.06))
    p = np.array([[0.45 * 80 * h + 0.3 * h, 0.52 * 80 * h + 0.17 * h]])
    return Scenario("static", world, h, 10 * h, vbar, times, tuple(p.copy() for _ in times))


def line(c: float, steps: int = 80) -> Scenario:
    """One robot on a straight line across the bay (about 1.2 cells a step)."""
    h = H
    vbar, times = _regular(c, steps)
    world = bay(120, 70, island=(0.7, 0.3, 0.04))
    a = np.array([0.1 * 120 * h, 0.4 * 70 * h])
    b = np.array([0.9 * 120 * h, 0.6 * 70 * h])
    s = np.linspace(0.0, 1.0, steps)
    pos = tuple((a + si * (b - a))[None] for si in s)
    return Scenario("line", world, h, 8 * h, vbar, times, pos)


def ring(c: float, steps: int = 100, period: int = 100) -> Scenario:
    """16 robots on a ring that contracts (radius 40 to 5 cells), clearing what it traps.

    The radius is ``22.5 + 17.5 cos(2πk / period)`` cells and the ring turns slowly;
    neighbours overlap (barrier at least 18 cells thick at radius 40), so intruders
    trapped inside can only be seen; at radius 5 the disks cover the whole interior.
    The motion is periodic: steps 100 and 1,000 see the same ring.
    """
    h = H
    vbar, times = _regular(c, steps)
    n = 130
    world = bay(n, n)
    centre = np.array([0.5 * n * h + 0.21 * h, 0.5 * n * h - 0.13 * h])
    k = np.arange(steps)
    radius = (22.5 + 17.5 * np.cos(2 * np.pi * k / period)) * h
    phase = 0.0123 * k
    ang = 2 * np.pi * np.arange(16) / 16
    pos = tuple(
        centre + r * np.column_stack([np.cos(ang + ph), np.sin(ang + ph)])
        for r, ph in zip(radius, phase, strict=True)
    )
    return Scenario("ring", world, h, 12 * h, vbar, times, pos)


def chain(c: float, steps: int = 100) -> Scenario:
    """A chain sweeping across the bay; one gap of 2.6 d lets intruders leak through.

    Neighbours are 1.2 d apart (barrier 9.6 cells thick) except the gap.
    """
    h = H
    vbar, times = _regular(c, steps)
    nx, ny = 150, 100
    world = bay(nx, ny, island=(0.35, 0.25, 0.03))
    d = 6 * h
    ys = [-0.05 * ny * h]
    while ys[-1] < 1.05 * ny * h:
        gap = 2.6 * d if abs(ys[-1] - 0.6 * ny * h) < 0.6 * d else 1.2 * d
        ys.append(ys[-1] + gap)
    ys_a = np.array(ys)
    xs = np.linspace(0.08, 0.9, steps) * nx * h + 0.31 * h
    pos = tuple(np.column_stack([np.full(len(ys_a), x), ys_a]) for x in xs)
    return Scenario("chain", world, h, d, vbar, times, pos)


def shuttle(c: float, steps: int = 200, period: int = 200) -> Scenario:
    """The chain of :func:`chain` sweeping back and forth across the bay (period 200 steps).

    At ``vbar·dt = 1`` cell the chain runs at about 1.24 vbar, the hard case behind a
    barrier; the motion is periodic, so steps 200 and 1,000 see the same chain.
    """
    base = chain(c, steps=2)
    h = base.h
    vbar, times = _regular(c, steps)
    ys = base.positions[0][:, 1]
    nx = 150
    u = (np.arange(steps) % period) / (period / 2)
    u = np.where(u <= 1.0, u, 2.0 - u)  # triangle wave 0 -> 1 -> 0
    xs = (0.08 + 0.82 * u) * nx * h + 0.31 * h
    pos = tuple(np.column_stack([np.full(len(ys), x), ys]) for x in xs)
    return Scenario("shuttle", base.world, h, base.d, vbar, times, pos)


def irregular(seed: int = 7, steps: int = 80) -> Scenario:
    """A wiper (five robots on a rotating arm) sampled at irregular times.

    ``vbar·dt`` is log-uniform in [0.1, 3.7] cells; each robot misses a sample with
    probability 0.2, and one sample has no robot at all.
    """
    h = H
    rng = np.random.default_rng(seed)
    vbar = h  # one cell per second
    dt = np.exp(rng.uniform(math.log(0.1), math.log(3.7), steps - 1))
    times = np.concatenate([[0.0], np.cumsum(dt)])
    n = 110
    world = bay(n, n, island=(0.3, 0.7, 0.04))
    pivot = np.array([0.52 * n * h + 0.4 * h, 0.47 * n * h])
    d = 7 * h
    radii = 1.4 * d * np.arange(5)
    omega = 1.5 * h / radii[-1]  # tip speed 1.5 cells/s
    pos = []
    for k, t in enumerate(times):
        th = omega * t
        p = pivot + radii[:, None] * np.array([math.cos(th), math.sin(th)])
        keep = rng.random(len(p)) >= 0.2
        if k == steps // 2:
            keep[:] = False
        if k == 0:
            keep[:] = True
        pos.append(p[keep])
    return Scenario("irregular", world, h, d, vbar, times, tuple(pos))


def wiper(c: float, steps: int = 100, period: int = 100) -> Scenario:
    """A rotating chain (five robots on an arm), one full turn every ``period`` steps."""
    h = H
    vbar, times = _regular(c, steps)
    n = 110
    world = bay(n, n, island=(0.3, 0.7, 0.04))
    pivot = np.array([0.52 * n * h + 0.4 * h, 0.47 * n * h])
    d = 7 * h
    radii = 1.4 * d * np.arange(5)
    th = 2 * np.pi * np.arange(steps) / period
    pos = tuple(pivot + radii[:, None] * np.array([math.cos(a), math.sin(a)]) for a in th)
    return Scenario("wiper", world, h, d, vbar, times, pos)


#: vbar·dt values (cells) that every regular scenario is run with.
SPEEDS = (0.1, 0.4, 1.0, 3.7)

REGULAR: dict[str, Callable[..., Scenario]] = {
    "static": static,
    "line": line,
    "ring": ring,
    "chain": chain,
}


def default_cases() -> list[tuple[str, float | None]]:
    """``(name, c)`` of every default-run case; ``c`` is None for irregular times."""
    cases: list[tuple[str, float | None]] = [(n, c) for n in REGULAR for c in SPEEDS]
    return cases + [("irregular", None)]


def make(name: str, c: float | None, **kw) -> Scenario:
    """Build scenario ``name`` with ``vbar·dt = c`` cells (ignored for 'irregular')."""
    if name == "irregular":
        return irregular(**kw)
    if name == "wiper":
        return wiper(c, **kw)  # type: ignore[arg-type]
    if name == "shuttle":
        return shuttle(c, **kw)  # type: ignore[arg-type]
    return REGULAR[name](c, **kw)


def coast(angle_deg: float, offset: float = 0.37, overshoot: float = 0.15, c: float = 1.0,
          steps: int = 80, d_cells: float = 6.0, speed: float = 1.5) -> Scenario:
    """A chain sweeping along a channel whose coasts run at ``angle_deg`` to the grid.

    The channel is a long strip 12 d wide; the chain spans it perpendicular to the
    coasts, 1.2 d between neighbours, and its two end disks reach only ``overshoot``
    cells past each coast. ``offset`` (cells) shifts the whole world off the grid
    lines. The chain outruns the intruders: everything behind it is cleared in the
    continuum, so a raster that judges coastal cells on the whole square (land
    included) loses the coastal strip and lets it follow the chain (issue 10). The
    chain moves ``speed`` vbar.
    """
    h = H
    vbar, times = _regular(c, steps)
    d = d_cells * h
    width = 8 * d
    length = speed * vbar * steps + 6 * d
    th = math.radians(angle_deg)
    u = np.array([math.cos(th), math.sin(th)])  # along the channel
    n = np.array([-math.sin(th), math.cos(th)])  # across
    o = np.array([offset * h + 3.1, 0.53 * offset * h + 2.3])
    corners = [o, o + length * u, o + length * u + width * n, o + width * n]
    world = shapely.Polygon(corners)
    q = d - overshoot * h  # end robots sit q inside each coast
    across = [q]
    while across[-1] < width - q - 1.2 * d:
        across.append(across[-1] + 1.2 * d)
    across.append(width - q)
    across = np.linspace(q, width - q, max(len(across), 2))
    pos = []
    for k in range(steps):
        s = 2 * d + speed * vbar * k
        pos.append(o + s * u + across[:, None] * n)
    return Scenario(f"coast{angle_deg:g}", world, h, d, vbar, times, tuple(pos))
