"""Small runs for the escape and audit tests: tracks written as CSV, observed with
:func:`securezone.commands.observe.observe_tracks` into a run folder.

Worlds are irregular polygons (metric, never aligned with the grid) with an island.
Each case: ``h`` the cell side, ``d`` the range, ``vbar`` and ``dt`` (one cell a step
unless told), robots as ``(K, n, 2)`` positions.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely

from .scenarios import bay as _observer_bay

H = 10.0  #: cell side (m)


def bay(nx: int, ny: int, h: float = H, island: tuple[float, float, float] | None = None):
    """The observer tests' irregular bay of about ``nx x ny`` cells (optional island ``(u, v, r)``)."""
    return _observer_bay(nx, ny, h=h, island=island)


def line_case(steps: int = 60, c: float = 1.0):
    """One robot crossing the bay on a straight line (about 1.3 cells a step)."""
    world = bay(100, 60, island=(0.7, 0.3, 0.05))
    a = np.array([0.1 * 100 * H, 0.4 * 60 * H])
    b = np.array([0.9 * 100 * H, 0.6 * 60 * H])
    s = np.linspace(0.0, 1.0, steps)
    pos = (a + s[:, None] * (b - a))[:, None, :]
    return dict(name="line", world=world, d=7 * H, vbar=c * H, dt=1.0, positions=pos)


def barrier_case(steps: int = 70, c: float = 1.0):
    """A chain of robots sweeping across the bay; one gap lets intruders through."""
    nx, ny = 110, 70
    world = bay(nx, ny, island=(0.35, 0.25, 0.03))
    d = 6 * H
    ys = [0.02 * ny * H]
    while ys[-1] < 0.98 * ny * H - 1.2 * d:
        gap = 2.6 * d if abs(ys[-1] - 0.6 * ny * H) < 0.6 * d else 1.2 * d
        ys.append(ys[-1] + gap)
    ys_a = np.array(ys)
    xs = np.linspace(0.08, 0.9, steps) * nx * H + 0.31 * H
    pos = np.stack([np.column_stack([np.full(len(ys_a), x), ys_a]) for x in xs])
    return dict(name="barrier", world=world, d=d, vbar=c * H, dt=1.0, positions=pos)


def ring_case(steps: int = 80, c: float = 1.0):
    """16 robots on a ring that contracts (radius 30 to 5 cells) and turns slowly."""
    n = 90
    world = bay(n, n)
    centre = np.array([0.5 * n * H + 0.21 * H, 0.5 * n * H - 0.13 * H])
    k = np.arange(steps)
    radius = (17.5 + 12.5 * np.cos(np.pi * k / (steps - 1))) * H
    phase = 0.0123 * k
    ang = 2 * np.pi * np.arange(16) / 16
    pos = np.stack([centre + r * np.column_stack([np.cos(ang + ph), np.sin(ang + ph)])
                    for r, ph in zip(radius, phase, strict=True)])
    return dict(name="ring", world=world, d=9 * H, vbar=c * H, dt=1.0, positions=pos)


def write_case(case: dict, folder: Path) -> tuple[Path, Path]:
    """Write ``tracks.csv`` and ``world.geojson`` (metric) for a case; return their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    pos = case["positions"]
    K, n = pos.shape[:2]
    t = np.arange(K) * case["dt"]
    tracks = folder / "tracks.csv"
    with open(tracks, "w") as f:
        f.write("t,robot,x,y\n")
        for k in range(K):
            for i in range(n):
                f.write(f"{t[k]:.6f},r{i},{pos[k, i, 0]:.6f},{pos[k, i, 1]:.6f}\n")
    world = folder / "world.geojson"
    world.write_text(json.dumps({
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "local metric"}},
        "features": [{"type": "Feature", "properties": {},
                      "geometry": shapely.geometry.mapping(case["world"])}],
    }))
    return tracks, world


def observe_case(case: dict, folder: Path, *, range_m: float | None = None) -> Path:
    """Observe a case into ``folder/run`` (``range_m`` overrides the case's range)."""
    from securezone.commands.observe import observe_tracks

    tracks, world = write_case(case, folder)
    out = folder / "run"
    # plain disks: the witness search and its checker model detection by disks (eq. 11);
    # with line-of-sight footprints (issue 17) the possible sets hold shadows that no
    # disk-avoiding witness can reach, see docs/visibility.md
    observe_tracks(tracks, range_m=float(case["d"] if range_m is None else range_m),
                   intruder_speed=float(case["vbar"]), out=out, world_spec=str(world), cell=H,
                   progress=False, png=False, gis=False, occlusion=False)
    return out


def smoothed_case_run(case: dict, folder: Path, *, open_boundary: bool = False) -> Path:
    """A run folder with the smoother's backward sets (what ``securezone run`` keeps).

    With ``open_boundary`` the world's left edge is a mouth through which intruders
    may enter at every sample (the observer is told so, and run.json says so).
    """
    from securezone.observer import ObserverSettings
    from securezone.observer.pipeline import run_smoother
    from securezone.proof.run import Run
    from securezone.world.grid import Grid, rasterize
    from securezone.world.sea import World

    geom = case["world"]
    mouth = None
    if open_boundary:
        ext = np.asarray(geom.exterior.coords)
        # the ring's edge that is most to the left (smallest mean x)
        mid = 0.5 * (ext[:-1, 0] + ext[1:, 0])
        e = int(np.argmin(mid))
        mouth = shapely.LineString([ext[e], ext[e + 1]])
    world = World(geometry=geom, name=case["name"], mouth=mouth)
    grid = Grid.covering(world.bounds, H)
    wr = rasterize(grid, geom)
    settings = ObserverSettings(detection_range=case["d"], intruder_speed=case["vbar"],
                                open_boundary=mouth if open_boundary else None)
    pos = case["positions"]
    K, n = pos.shape[:2]
    times = np.arange(K) * case["dt"]
    sm = run_smoother(wr, settings, times, list(pos))
    out = folder / "run"
    Run(world=world, grid=grid, detection_range=case["d"], intruder_speed=case["vbar"],
        position_error=0.0, times=times, pos_t=np.repeat(times, n),
        pos_x=pos[:, :, 0].ravel(), pos_y=pos[:, :, 1].ravel(),
        pos_robot=np.tile([f"r{i}" for i in range(n)], K),
        possible=sm.forward.possible, possible_backward=sm.backward.possible,
        ).save(out, extra={"command": "test", "open_boundary": bool(open_boundary)})
    return out
