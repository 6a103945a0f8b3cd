"""``securezone audit``: attack a run's secure zone with many evasive intruders.

See :mod:`securezone.proof.audit`. Writes ``audit.json`` and ``audit.png`` into the run
folder; exit status 1 when an undetected intruder was inside the reported secure zone
(the guarantee failed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..progress import Progress
from ..viz.audit import save_audit_png

__all__ = ["register", "audit_command"]

def audit_command(run_dir: Path, *, intruders: int = 10_000, seed: int = 0,
                  true_range: float | None = None, png: bool = True, progress: bool | None = None,
                  out: Path | None = None) -> dict:
    """Run :func:`securezone.proof.audit.audit` on a run folder; write audit.json and audit.png."""
    from ..io import check_output_folder, write_json
    from ..proof.audit import audit
    from ..proof.problem import EscapeProblem
    from ..proof.run import PossibleSets, Run

    run = Run.load(run_dir)
    out_dir = check_output_folder(Path(run_dir) if out is None else Path(out))
    if true_range is not None and not (np.isfinite(true_range) and true_range > 0):
        raise InputError(f"--range must be a positive number of metres, got {true_range!r}")
    bar = Progress(len(run.times) - 1, "audit", progress)

    def cb(k, K):
        bar.update(1)

    prob = EscapeProblem.from_run(run, d=true_range)
    sets = PossibleSets(run, prob.raster)
    try:
        res = audit(run, intruders=intruders, seed=seed, true_range=true_range, possible_sets=sets,
                    progress=cb)
    finally:
        bar.close()
    summary = res.to_json()
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "audit.json", summary)
    if png:
        save_audit_png(out_dir / "audit.png", res, prob, sets, seed=seed, world=run.world)
    summary["out"] = str(out_dir / "audit.json")
    return summary


def register(app: typer.Typer) -> None:
    """Add ``securezone audit`` to the CLI."""

    @app.command("audit")
    def audit_cmd(
        run_dir: Path = typer.Argument(
            ..., help="Output folder of 'securezone observe' or 'securezone run'."),
        intruders: int = typer.Option(10_000, "--intruders", help="Number of simulated intruders."),
        seed: int = typer.Option(0, "--seed", help="Seed of the random generator."),
        true_range: float | None = typer.Option(
            None, "--range", help="Detection range of the simulation (m); default the run's range."),
        progress: bool | None = typer.Option(None, "--progress/--no-progress",
                                             help="Progress bar (default: on a terminal)."),
        out: Path | None = typer.Option(
            None, "--out", help="Output folder for audit.json and audit.png (default: RUN_DIR)."),
    ) -> None:
        """Attack the reported secure zone with evasive intruders; 0 may be inside it.

        Random walks, flight from the nearest robot, coast hugging, witness paths and a
        greedy search for the secure zone, every intruder at most vbar and inside O.
        Writes audit.json and audit.png into --out (default RUN_DIR); exit status 1 if an undetected
        intruder was ever inside the reported secure zone (the guarantee failed).
        """
        s = audit_command(run_dir, intruders=intruders, seed=seed, true_range=true_range,
                          progress=progress, out=out)
        wf = s["witness_fraction"]
        typer.echo(
            f"{s['intruders']} intruders: {s['detected']} detected, {s['undetected']} undetected, "
            f"{s['inside_secure_zone']} inside the secure zone; witness fraction "
            f"{100 * wf['outside_band']:.1f}% outside the {wf['band_cells']}-cell band "
            f"({100 * wf['all']:.1f}% of X); {s['elapsed_s']:.1f} s -> {s['out']}"
        )
        if s["inside_secure_zone"] > 0:
            typer.echo(
                f"securezone: GUARANTEE FAILED: {s['inside_secure_zone']} undetected intruders were "
                f"inside the reported secure zone ({s['violations_confirmed']} confirmed by the exact "
                "checker); see audit.png", err=True)
            raise typer.Exit(1)
