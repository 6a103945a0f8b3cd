"""``securezone escape``: an undetected intruder's way to a point, or why there is none.

The escape problem of the paper's conclusion: on the intruder's side, show a
trajectory that reaches a point undetected (a *witness*, :mod:`securezone.proof.search`),
which proves the point is not secure; where the raster says "possible" but no exact
path exists, the point lies in the uncertainty band.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..io import check_output_file, write_json
from ..io.sampling import sample_index
from ..proof import escape as proof_escape
from ..proof.run import Run
from ..viz.escape import draw_escape_map
from ._args import parse_point

__all__ = ["register", "escape_to", "escape_map", "parse_point"]

#: exit status when no witness is found: secure, in the uncertainty band, not in O
EXIT_STATUS = {"secure": 3, "band": 4, "outside": 5}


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
    """``securezone escape --to``: search a witness to one point, write its GeoJSON Feature.

    ``to`` is (lon, lat) for geographic runs, else metres; ``at`` a sample time (default
    the last); see :func:`securezone.proof.escape.escape_to`. Returns a summary.
    """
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
    p = np.array([float(np.asarray(px).ravel()[0]), float(np.asarray(py).ravel()[0])])
    ans = proof_escape.escape_to(run, p, k, causal=causal, range_m=range_m)
    w, prob = ans.witness, ans.problem
    feat = _feature(frame, w, target_in=to, status=ans.status, extra={
        "at": float(run.times[k]), "sample_index": int(k), "detail": ans.detail,
        "complete": ans.complete, "range_m": float(prob.d), "intruder_speed_mps": float(prob.vbar),
    })
    write_json(out, feat)
    return {"found": w is not None, "status": ans.status, "detail": ans.detail, "out": str(out),
            "k": k, "t": float(run.times[k]), "elapsed_s": time.perf_counter() - t0,
            "check_failures": ans.check_failures, "witness_in_secure": ans.witness_in_secure}


def escape_map(run_dir: Path, *, samples: int = 600, seed: int = 0, at: float | None = None,
               out: Path | None = None, causal: bool = False, paths: int = 12) -> dict:
    """``securezone escape --map``: witnesses to sampled targets, drawn and summarized.

    Writes ``escape_map.png`` (or ``out``) and ``escape_map.json`` beside it.
    """
    t0 = time.perf_counter()
    run = Run.load(run_dir)
    out = check_output_file(out or (Path(run_dir) / "escape_map.png"))
    k = sample_index(run.times, at)
    emap = proof_escape.escape_map(run, k, samples=samples, seed=seed, causal=causal)
    draw_escape_map(out, emap, paths=paths, world=run.world)
    summary = dict(emap.summary, out=str(out), elapsed_s=time.perf_counter() - t0)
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
        status 0: found; 3: the point is reported secure; 4: it is in the uncertainty band;
        5: it is not in the world O; 1: a witness into the reported secure zone.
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
        raise typer.Exit(EXIT_STATUS[s["status"]])
