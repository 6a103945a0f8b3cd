"""``securezone sweep``: a fleet sizing study, many missions on one machine or a Dask cluster."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("sweep")
    def sweep(
        scenario: str | None = typer.Argument(
            None, help="A built-in scenario (default: biscay) or a .yaml/.toml file (YAML: maybe with a "
                       "sweep: block of axes)."),
        vary: list[str] = typer.Option(
            [], "--vary", help="KEY=VALUES, one axis of the product: START:STOP:STEP (stop included) or "
                               "a,b,c; KEY is a scenario key, dotted for nested ones (robot.speed_max_mps)."),
        zipped: list[str] = typer.Option(
            [], "--zip", help="KEY=VALUES varied together with the other --zip options (one axis)."),
        repeat: int | None = typer.Option(None, "--repeat", help="Cases per point (scenarios with a seed)."),
        seed: int | None = typer.Option(None, "--seed", help="First seed of the repeats."),
        out: Path = typer.Option(Path("securezone-sweep"), "--out", help="Sweep folder (a rerun resumes)."),
        workers: int = typer.Option(2, "--workers", help="Local Dask worker processes (one thread "
                                                         "each); 0: one by one in this process."),
        scheduler: str | None = typer.Option(None, "--scheduler", help="Address of a running Dask "
                                                                       "scheduler (tcp://host:8786)."),
        target: float | None = typer.Option(None, "--target",
                                            help="Fraction of the sea to prove, e.g. 0.95."),
        within: str | None = typer.Option(None, "--within", help="Deadline for --target, e.g. 2d, 36 h."),
        case_outputs: bool = typer.Option(False, "--case-outputs", help="Also write each mission's maps "
                                          "and run record under cases/<id>/mission/ (no animation)."),
        retry_failed: bool = typer.Option(False, "--retry-failed", help="Recompute failed cases."),
        progress: bool | None = typer.Option(None, "--progress/--no-progress",
                                             help="A bar over the cases (default: on a terminal)."),
    ) -> None:
        """Run a mission for every combination of the varied scenario values.

        Writes into --out: cases/<id>/ (case.json, summary.json), sweep.parquet and
        sweep.csv (one row per case: the varied keys, secured_fraction_final,
        time_to_95_percent_s, sweep_efficiency, robots_on_land_fraction, elapsed_s, error),
        sweep.json (the axes and the answer) and sweep.png. With --target and --within it
        prints the smallest value of the first varied key that meets them, per value of
        the others.
        """
        from ..errors import InputError
        from ..mission.sweep import format_answer, load_study, plan_cases, run_sweep

        if workers < 0:
            raise InputError(f"--workers {workers}: give a number of processes >= 0")
        study = load_study(scenario, vary, zipped, repeat=repeat, seed=seed, target=target, within=within)
        cases = plan_cases(study)  # every case checked before any runs
        where = scheduler or ("this process" if workers == 0 else f"{workers} local workers")
        typer.echo(f"{study.base.name}: {len(cases)} cases over {', '.join(study.keys)} on {where} -> {out}",
                   err=True)
        res = run_sweep(study, out, workers=workers, scheduler=scheduler, case_outputs=case_outputs,
                        retry_failed=retry_failed, progress=progress,
                        on_event=lambda msg: typer.echo(msg, err=True))
        failed = sum(1 for r in res.rows if r.get("error"))
        typer.echo(f"{len(res.rows)} cases: {len(res.ran)} run, {len(res.skipped)} already done, {failed} "
                   f"failed (see the error column), {res.wall_s:.0f} s -> {out / 'sweep.parquet'}, "
                   f"{out / 'sweep.csv'}, {out / 'sweep.png'}")
        if res.answer:
            typer.echo(f"smallest {','.join(study.axes[0].keys)} proving {100 * study.target:g}% within "
                       f"{study.within_s / 86400:g} d:")
            for line in format_answer(study, res.answer):
                typer.echo(f"  {line}")
