"""``securezone escape``: an undetected intruder's way to a point, or why there is none.

The escape problem of the paper's conclusion: on the intruder's side, show a
trajectory that reaches a point undetected (a *witness*, :mod:`securezone.proof.search`),
which proves the point is not secure; where the raster says "possible" but no exact
path exists, the point lies in the uncertainty band.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..io import check_output_file
from ..io.sampling import sample_index
from ._args import parse_point

__all__ = ["register", "escape_to", "escape_map", "parse_point"]

#: exit status when the point is secure or in the uncertainty band
NO_WITNESS = 3


def _to_input(frame, pts: np.ndarray) -> np.ndarray:
    if not frame.geographic or len(pts) == 0:
        return np.asarray(pts, float)
    lon, lat = frame.to_input(pts[:, 0], pts[:, 1])
    return np.column_stack([lon, lat])


def _feature(frame, w, *, target_in, status: str, extra: dict) -> dict:
    props = {"status": status, "found": w is not None, "target": list(target_in), **extra}
    if w is None:
        return {"type": "Feature", "geometry": None, "properties": props}
    pts = _to_input(frame, w.points)
    props.update({
        "times": [float(t) for t in w.times],
        "start_index": int(w.start_index),
        "entry": w.entry,
        "checked": True,
        "crs": "lon/lat (WGS 84)" if frame.geographic else "metric (run frame)",
    })
    if len(pts) == 1:
        geom = {"type": "Point", "coordinates": [float(pts[0, 0]), float(pts[0, 1])]}
    else:
        geom = {"type": "LineString", "coordinates": [[float(x), float(y)] for x, y in pts]}
    return {"type": "Feature", "geometry": geom, "properties": props}


def escape_to(run_dir: Path, to: tuple[float, float], at: float | None = None, *,
              out: Path | None = None, causal: bool = False, range_m: float | None = None) -> dict:
    """Search a witness to one point; write the GeoJSON Feature; return a summary.

    Parameters
    ----------
    run_dir
        Output folder of ``securezone observe`` or ``securezone run``.
    to
        Target (lon, lat for geographic runs, else metres).
    at
        Sample time (s); default the last one.
    out
        GeoJSON file (default ``run_dir/escape.geojson``).
    causal
        For smoothed runs, only require the path up to ``at`` (the forward sense),
        not an undetected continuation to the end.
    range_m
        Detection range the path must avoid (default: the run's range); for instance
        ``range + position_error`` for paths that hold whatever the robots' errors.
    """
    from ..io import write_json
    from ..proof.classify import classify_targets
    from ..proof.problem import EscapeProblem
    from ..proof.run import PossibleSets, Run
    from ..proof.search import find_witnesses

    t0 = time.perf_counter()
    run = Run.load(run_dir)
    frame = run.world.frame
    out = check_output_file(out or (Path(run_dir) / "escape.geojson"))
    k = sample_index(run.times, at)
    if frame.geographic and not (-180 <= to[0] <= 180 and -90 <= to[1] <= 90):
        raise InputError(
            f"--to {to[0]:g},{to[1]:g} is not a lon/lat point but the run is geographic: give "
            "LON,LAT in degrees",
            str(run_dir),
        )
    px, py = frame.to_metric(np.array([to[0]]), np.array([to[1]]))
    p = np.array([[float(np.asarray(px).ravel()[0]), float(np.asarray(py).ravel()[0])]])
    if range_m is not None and not (math.isfinite(range_m) and range_m > 0):
        raise InputError(f"--range must be a positive number of metres, got {range_m!r}")
    prob = EscapeProblem.from_run(run, d=range_m)
    sets = PossibleSets(run, prob.raster)
    complete = sets.smoothed and not causal
    res = find_witnesses(prob, {k: p}, complete=complete)
    w = res[k][0]
    cl = classify_targets(prob, k, p, sets.mask(k, smoothed=complete), [w])
    status = str(cl.status[0])
    detail = {
        "witness": "an undetected intruder can be there: the path is a witness",
        "secure": "reported secure: no witness (as the guarantee requires)",
        "band": "possible per the raster, but no exact path was found: the point is in the "
                "uncertainty band",
        "outside": "the point is not in the world O",
    }[status]
    if status == "witness" and bool(cl.witness_in_secure[0]):
        detail = "A WITNESS INTO THE REPORTED SECURE ZONE: the guarantee failed here"
    feat = _feature(frame, w, target_in=to, status=status, extra={
        "at": float(run.times[k]), "sample_index": int(k), "detail": detail,
        "complete": bool(complete), "range_m": float(prob.d), "intruder_speed_mps": float(prob.vbar),
    })
    write_json(out, feat)
    return {"found": w is not None, "status": status, "detail": detail, "out": str(out),
            "k": k, "t": float(run.times[k]), "elapsed_s": time.perf_counter() - t0,
            "check_failures": res.check_failures, "witness_in_secure": bool(cl.witness_in_secure[0])}


def escape_map(run_dir: Path, *, samples: int = 600, seed: int = 0, at: float | None = None,
               out: Path | None = None, causal: bool = False, paths: int = 12) -> dict:
    """Sample targets at one time, search witnesses, and draw where they exist.

    Writes ``escape_map.png`` (or ``out``) and ``escape_map.json`` in ``run_dir``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from ..io import atomic_path, write_json
    from ..proof.classify import classify_targets, sample_targets
    from ..proof.problem import EscapeProblem
    from ..proof.run import PossibleSets, Run
    from ..proof.search import find_witnesses
    from ..viz.maps import SECURE, X_BLUE, add_scale_bar, classify, draw_classes

    if samples < 1:
        raise InputError(f"--samples must be >= 1, got {samples}")
    t0 = time.perf_counter()
    run = Run.load(run_dir)
    k = sample_index(run.times, at)
    prob = EscapeProblem.from_run(run)
    sets = PossibleSets(run, prob.raster)
    complete = sets.smoothed and not causal
    pm = sets.mask(k, smoothed=complete)
    rng = np.random.default_rng(seed)
    n_sec = max(samples // 10, 1)
    tg = np.vstack([
        sample_targets(prob.raster, pm, samples, rng, prob.geometry),
        sample_targets(prob.raster, prob.raster.outer & ~pm, n_sec, rng, prob.geometry),
    ])
    res = find_witnesses(prob, {k: tg}, complete=complete)
    cl = classify_targets(prob, k, tg, pm, res[k])
    counts = cl.counts()
    far = ~cl.in_band_zone & (cl.status != "secure") & (cl.status != "outside")
    has = cl.status == "witness"
    in_x = (cl.status == "witness") | (cl.status == "band")
    summary = {
        "t": float(run.times[k]), "sample_index": int(k), "samples": int(len(tg)),
        "counts": counts,
        "witness_fraction_all": float(has[in_x].mean()) if in_x.any() else 1.0,
        "witness_fraction_outside_band": float(has[far].mean()) if far.any() else 1.0,
        "witness_in_secure": int(cl.witness_in_secure.sum()),
        "check_failures": int(res.check_failures),
        "complete": bool(complete),
    }
    # --- the picture
    g = prob.grid
    classes = classify(prob.raster, prob.raster.outer & ~pm)
    fig_w = 8.0
    fig, ax = plt.subplots(figsize=(fig_w, max(3.5, fig_w * g.ny / max(g.nx, 1))))
    draw_classes(ax, prob.raster, classes)
    # the longest witness paths (most of the others wait where they are)
    wl = [w for w in cl.witnesses if w is not None]
    lengths = [float(np.hypot(*np.diff(w.points, axis=0).T).sum()) if len(w.points) > 1 else 0.0
               for w in wl]
    for q in np.argsort(lengths)[::-1][:paths]:
        w = wl[q]
        ax.plot(w.points[:, 0], w.points[:, 1], color="k", lw=1.6, alpha=0.6)
        ax.plot(w.points[:, 0], w.points[:, 1], color="w", lw=0.8)
    st = cl.status
    pts = cl.targets
    ax.plot(pts[st == "witness", 0], pts[st == "witness", 1], "o", ms=2.2, mfc="#37d67a",
            mec="k", mew=0.2, ls="none")
    ax.plot(pts[st == "band", 0], pts[st == "band", 1], "x", ms=3.5, color="#ff8c00", ls="none")
    bad = cl.witness_in_secure
    if bad.any():
        ax.plot(pts[bad, 0], pts[bad, 1], "*", ms=9, color="red", ls="none")
    last = prob.positions[k]
    if len(last):
        ax.plot(last[:, 0], last[:, 1], "o", ms=3, mfc="#ffd400", mec="k", mew=0.3, ls="none")
    ax.set_xlim(g.x0, g.x0 + g.nx * g.h)
    ax.set_ylim(g.y0, g.y0 + g.ny * g.h)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    add_scale_bar(ax)
    handles = [
        Patch(color=X_BLUE, label="X: possible (raster)"),
        Patch(color=SECURE, label="secure (guaranteed)"),
        Line2D([], [], marker="o", ls="none", mfc="#37d67a", mec="k", label=f"witness ({counts['witness']})"),
        Line2D([], [], marker="x", ls="none", color="#ff8c00",
               label=f"no witness: uncertainty band ({counts['band']})"),
        Line2D([], [], color="w", label="longest witness paths"),
    ]
    if bad.any():
        handles.append(Line2D([], [], marker="*", ls="none", color="red",
                              label=f"witness INTO the secure zone ({int(bad.sum())})"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_title(f"escape at t = {run.times[k]:g} s: witnesses for "
                 f"{100 * summary['witness_fraction_outside_band']:.1f}% of X outside the 2-cell band "
                 f"({100 * summary['witness_fraction_all']:.1f}% of all)", fontsize=9)
    fig.tight_layout()
    out = out or (Path(run_dir) / "escape_map.png")
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    summary["out"] = str(out)
    summary["elapsed_s"] = time.perf_counter() - t0
    write_json(Path(out).with_suffix(".json"), summary)
    return summary


def register(app: typer.Typer) -> None:
    """Add ``securezone escape`` to the CLI."""

    @app.command("escape")
    def escape(
        run_dir: Path = typer.Argument(
            ..., help="Output folder of 'securezone observe' or 'securezone run'."),
        to: str | None = typer.Option(
            None, "--to", help="Target X,Y (lon,lat for geographic runs)."),
        at: float | None = typer.Option(
            None, "--at", help="Sample time T (s) of the target; default the last."),
        out: Path | None = typer.Option(None, "--out", help="Output file (default RUN_DIR/escape.geojson, "
                                        "or RUN_DIR/escape_map.png with --map)."),
        map_: bool = typer.Option(False, "--map", help="Sample many targets and draw where witnesses exist."),
        samples: int = typer.Option(600, "--samples", help="Targets sampled in X for --map."),
        seed: int = typer.Option(0, "--seed", help="Seed of the sampled targets (--map)."),
        causal: bool = typer.Option(False, "--causal", help="Smoothed runs: only require the path up to T."),
        range_m: float | None = typer.Option(
            None, "--range", help="Detection range the path avoids (m); default the run's range."),
    ) -> None:
        """Show an undetected intruder's way to a point (a witness), or say why there is none.

        The path has one vertex per sample time from the first to T, moves at most
        vbar*dt per step along straight segments inside O and is outside every detection
        disk (full range) at every sample time; it is checked in exact geometry. Exit
        status 0: found; 3: the point is secure or in the uncertainty band.
        """
        if map_:
            if to is not None:
                raise InputError("give either --to (one target) or --map (many), not both")
            s = escape_map(run_dir, samples=samples, seed=seed, at=at, out=out, causal=causal)
            c = s["counts"]
            typer.echo(
                f"t={s['t']:g} s: {c['witness']} witnesses, {c['band']} in the uncertainty band, "
                f"{c['secure']} secure of {s['samples']} targets; witness fraction "
                f"{100 * s['witness_fraction_outside_band']:.1f}% outside the 2-cell band "
                f"({100 * s['witness_fraction_all']:.1f}% of X) -> {s['out']}"
            )
            if s["witness_in_secure"]:
                typer.echo(f"securezone: GUARANTEE FAILED: {s['witness_in_secure']} witnesses reach "
                           "the reported secure zone", err=True)
                raise typer.Exit(1)
            return
        if to is None:
            raise InputError("give the target with --to X,Y (lon,lat for geographic runs), or --map")
        s = escape_to(run_dir, parse_point(to), at, out=out, causal=causal, range_m=range_m)
        if s["found"]:
            typer.echo(f"witness found: an undetected intruder reaches ({to}) at t={s['t']:g} s "
                       f"-> {s['out']}")
            if s["witness_in_secure"]:
                typer.echo("securezone: GUARANTEE FAILED: the point is in the reported secure zone",
                           err=True)
                raise typer.Exit(1)
            return
        typer.echo(f"no witness to ({to}) at t={s['t']:g} s: {s['detail']} -> {s['out']}")
        raise typer.Exit(NO_WITNESS)
