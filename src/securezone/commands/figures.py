"""``securezone figures``: the paper's figures 1 to 6, redrawn from the code.

1. flocking of 20 unit-speed robots from a random start (section 2.1);
2. 20 robots on the moving ellipse ``w = R D c`` (section 2.2);
3. the convoy: a leader and 6 followers 5 m apart on its path (section 2.3);
4. the world O: the Bay of Biscay (section 4);
5. two robots: (a) the static case of equation (12), (b)-(d) the secure zone with an
   intruder of speed ``vbar`` as the robots move (eq. 2 with ``F = D(0, vbar)``);
6. the barrier over the bay (section 4.3), from the ``biscay-quick`` scenario.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..io import check_output_folder

__all__ = ["register", "make_figures", "FIGURES"]

FIGURES = {
    1: "fig1_flocking.png",
    2: "fig2_ellipse.png",
    3: "fig3_convoy.png",
    4: "fig4_world.png",
    5: "fig5_two_robots.png",
    6: "fig6_barrier.png",
}


def _fig1(path: Path) -> None:
    from ..fleet.simulate import simulate_flocking
    from ..viz.fleet import save_snapshots

    sim = simulate_flocking(m=20, duration=100.0, dt=0.1, seed=1)
    save_snapshots(sim, path, title="Figure 1: flocking of 20 robots from a random start (section 2.1)")


def _fig2(path: Path) -> None:
    from ..fleet.simulate import simulate_ellipse
    from ..viz.fleet import save_snapshots

    sim = simulate_ellipse(m=20, duration=2 * math.pi / 0.1, dt=0.1, seed=0)
    save_snapshots(sim, path, title="Figure 2: 20 robots go to their setpoints on the moving ellipse "
                                    "w = R(at) D(t) c(t) and follow it (section 2.2)")


def _fig3(path: Path) -> None:
    from ..fleet.simulate import simulate_convoy
    from ..viz.fleet import save_snapshots

    sim = simulate_convoy(followers=6, duration=100.0, dt=0.1, seed=0)
    save_snapshots(sim, path, title="Figure 3: a leader (red) and 6 followers 5 m apart along its path "
                                    "(section 2.3)")


def _fig4(path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ..io import atomic_path
    from ..viz import mission as vm
    from ..viz.maps import ClassLayer, add_scale_bar
    from ..world.grid import Grid, rasterize
    from ..world.sea import builtin_world

    w = builtin_world("biscay")
    g = Grid.covering(w.bounds, 1000.0)
    wr = rasterize(g, w.geometry)
    cls = np.where(wr.outer, 1, np.where(vm._ocean_mask(w, wr), 5, 0)).astype(np.uint8)
    fig, ax = plt.subplots(figsize=(6.2, 5.8))
    layer = ClassLayer(ax, cls, g.extent, cmap=vm._CMAP, vmax=5)
    for ring in [w.geometry.exterior, *w.geometry.interiors]:
        x, y = ring.xy
        ax.plot(x, y, color="k", lw=0.3)
    vm._mouth(ax, w, False)
    ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
    ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
    ax.set_aspect("equal")
    vm.draw_graticule(ax, w)
    add_scale_bar(ax)
    ax.legend(handles=[Patch(color=vm.X_BLUE, label=f"O: the sea, {w.area / 1e6:,.0f} km²"),
                       Patch(color=vm.LAND, label="land (islands are holes of O)"),
                       Patch(color=vm.OCEAN, label="the Atlantic, beyond the mouth")],
              loc="upper left", fontsize=7)
    ax.set_title("Figure 4: the world O, the Bay of Biscay east of Cape Ortegal - Penmarc'h\n"
                 "(GSHHS high; the virtual intruder is somewhere in the blue set)", fontsize=8.5)
    fig.tight_layout()
    layer.fit(100)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def _fig5(path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Patch

    from ..io import atomic_path
    from ..observer import Observer, ObserverSettings
    from ..viz.maps import BAND, ROBOT, SECURE, X_BLUE, classify, draw_classes
    from ..world.grid import Grid, rasterize
    from ..world.sea import World

    world = World.from_bbox(0.0, 0.0, 120.0, 80.0, name="box")
    g = Grid.covering(world.bounds, 0.5)
    wr = rasterize(g, world.geometry)
    d, vbar, v, dt = 12.0, 0.5, 1.5, 0.5
    start = np.array([[15.0, 30.0], [15.0, 50.0]])

    def pos(t):
        return start + np.array([v * t, 0.0])

    obs = Observer(wr, ObserverSettings(detection_range=d, intruder_speed=vbar))
    shots = {0.0: None, 20.0: None, 40.0: None, 60.0: None}
    obs.start(0.0, pos(0.0))
    shots[0.0] = (obs.secure_inner(), obs.secure_outer())
    for k in range(1, int(60.0 / dt) + 1):
        t = k * dt
        obs.update(t, pos(t))
        if t in shots:
            shots[t] = (obs.secure_inner(), obs.secure_outer())
    fig, axes = plt.subplots(1, 4, figsize=(13.0, 2.9))
    layers = []
    for ax, (t, (inner, outer)), label in zip(axes, shots.items(), "abcd", strict=True):
        layers.append(draw_classes(ax, wr, classify(wr, inner, outer)))
        for p in pos(t):
            ax.add_patch(Circle(p, d, fill=False, ec="k", lw=0.5, ls="--"))
        ax.plot(*pos(t).T, "o", ms=5, mfc=ROBOT, mec="k", mew=0.5)
        ax.set_xlim(0, 120)
        ax.set_ylim(0, 80)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        if t == 0:
            ax.set_title("(a) static case, eq. (12):\nX = O ∩ ⋂ g⁻¹([d, ∞])", fontsize=8)
        else:
            ax.set_title(f"({label}) moving intruder, |ẋ| ≤ v̄ = {vbar:g} m/s: t = {t:g} s", fontsize=8)
    fig.legend(handles=[Patch(color=X_BLUE, label="X: may hold the intruder"),
                        Patch(color=SECURE, label="secure (guaranteed)"),
                        Patch(color=BAND, label="uncertainty band")],
               loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.suptitle(f"Figure 5: two robots (d = {d:g} m) moving right at {v:g} m/s; no intruder can be "
                 "in the magenta zone", fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    for layer in layers:
        layer.fit(100)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def _fig6(path: Path) -> None:
    import tempfile

    from ..mission.runner import run_mission
    from ..mission.scenario import resolve_scenario
    from ..viz import mission as vm

    sc = resolve_scenario("biscay-quick")
    with tempfile.TemporaryDirectory() as tmp:
        res = run_mission(sc, tmp, progress=False, outputs=False)
    K = len(res.times)
    panels = []
    for k in (K // 5, K // 2, (4 * K) // 5):
        causal, anti = res.masks(k)
        t = float(res.times[k])
        panels.append(vm.Panel(t=t, secure=causal, outer=None, anticausal=anti, positions=res.positions[k],
                               curve=res.strategy.curve(t),
                               fraction=float(res.raster.area_of(causal) / res.raster.area)))
    vm.save_mission_map(path, res.world, res.raster, panels, dpi=90,
                        title="Figure 6: the flat ellipse moves, turns and stretches to extend the secure "
                              f"zone (magenta); robots in yellow ({sc.name}: {sc.robots} robots, "
                              f"d = {sc.range_m / 1e3:g} km)")


_MAKERS = {1: _fig1, 2: _fig2, 3: _fig3, 4: _fig4, 5: _fig5, 6: _fig6}


def make_figures(out: Path, which: list[int] | None = None, echo=None) -> list[Path]:
    """Draw the requested figures (default all) into ``out``; return the files written."""
    which = sorted(set(which or FIGURES))
    bad = [k for k in which if k not in FIGURES]
    if bad:
        raise InputError(f"--only {bad[0]}: the paper has figures 1 to 6")
    check_output_folder(out)
    files = []
    for k in which:
        t0 = time.perf_counter()
        p = out / FIGURES[k]
        _MAKERS[k](p)
        files.append(p)
        if echo:
            echo(f"figure {k}: {p} ({time.perf_counter() - t0:.1f} s)")
    return files


def register(app: typer.Typer) -> None:
    @app.command("figures")
    def figures(
        out: Path = typer.Option(Path("figures"), "--out", help="Output folder."),
        only: list[int] | None = typer.Option(None, "--only", help="Only this figure (1-6; repeatable)."),
    ) -> None:
        """Redraw the paper's figures 1 to 6 from the code (PNG files in --out)."""
        make_figures(out, only, echo=typer.echo)
