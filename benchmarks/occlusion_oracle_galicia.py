"""The line-of-sight observer and the plain disks against the continuous line-of-sight
oracle on a clipped corner of a recorded run (issue 17, docs/visibility.md).

Clipping the world to a box only removes intruder paths, so the clipped oracle's X
is a subset of the full world's X in the box, as long as the detections are the same:
line of sight is therefore computed with the *full* world's coast (the box's sides are
open sea, not obstacles), for the oracle and for the raster. A secure zone that
shrinks in the box then shows a real leak of the full world.

Run: ``python benchmarks/occlusion_oracle_galicia.py RUN_DIR XMIN YMIN XMAX YMAX STEPS [CELL]``
(metric frame of the run's world), e.g. a ``securezone run --no-occlusion`` folder and
``-330000 -230000 -230000 -140000 80`` for the Galician end of the default barrier.

``--regular``: the oracle snaps X to 1e-6 m after each step
(``LineOfSightOracle(regular=True)``). GEOS leaves parts of ``O - V`` of zero width
(separate lines and spikes on polygons, area ~1e-9 m²) along a boundary that X shares
with a visible polygon, e.g. a coast edge that faces the robot; buffered by vbar dt at
the next step such a line becomes a region of X no intruder could hold. On the Seto run
(Iyo-nada box, ``-150000 -75000 -90000 -20000``) the plain oracle then reports 0.3-0.9 %
of "violation" at samples 80-100; with ``--regular`` there is none
(docs/visibility.md).
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import shapely  # noqa: E402

from oracles import line_of_sight as lo  # noqa: E402
from oracles import observer as orc  # noqa: E402
from securezone.observer import Observer, ObserverSettings  # noqa: E402
from securezone.observer.visibility import occlusion_for  # noqa: E402
from securezone.proof.run import Run  # noqa: E402
from securezone.world.grid import Grid, rasterize  # noqa: E402

regular = "--regular" in sys.argv
if regular:
    sys.argv.remove("--regular")

r = Run.load(sys.argv[1])
W = r.world.geometry
x0, y0, x1, y1 = (float(v) for v in sys.argv[2:6])
steps = int(sys.argv[6])
h = float(sys.argv[7]) if len(sys.argv) > 7 else r.grid.h
w = shapely.intersection(W, shapely.box(x0, y0, x1, y1))
w = max(shapely.get_parts(w), key=lambda g: g.area) if w.geom_type == "MultiPolygon" else w
print("edges", len(lo.edges(w)), "area km2", w.area / 1e6)
g = Grid.covering(w.bounds, h)
wr = rasterize(g, w)
d, vbar = r.detection_range, r.intruder_speed
obs = {o: Observer(wr, ObserverSettings(detection_range=d, intruder_speed=vbar,
                                         occlusion=occlusion_for(W, d, h, o)))
       for o in (True, False)}
ora = lo.LineOfSightOracle(w, d, vbar, regular=regular)
ora._edges = lo.edges(W)  # the full world's coast: the box's sides do not block
t0 = time.perf_counter()
for k in range(steps):
    p = r.positions_at(k)
    sel = (p[:, 0] > x0 - d) & (p[:, 0] < x1 + d) & (p[:, 1] > y0 - d) & (p[:, 1] < y1 + d)
    p = p[sel]
    for o in obs.values():
        (o.start if k == 0 else o.update)(r.times[k], p)
    (ora.start if k == 0 else ora.update)(r.times[k], p)
    if k % 10 == 0 or k == steps - 1:
        sec = ora.secure()
        c = orc.compare(obs[True].secure_inner(), g.x0, g.y0, h, w, sec)
        cp = orc.compare(obs[False].secure_inner(), g.x0, g.y0, h, w, sec)
        print(k, f"robots {sel.sum()}, LOS oracle S {c.oracle_area / 1e6:.1f} km2; raster LOS "
              f"{c.reported_area / 1e6:.1f} km2 (violation {c.violation_pct:.3f}%); plain disks "
              f"{cp.reported_area / 1e6:.1f} km2 (outside the LOS oracle's S {cp.violation_pct:.2f}%), "
              f"{time.perf_counter() - t0:.0f}s", flush=True)
