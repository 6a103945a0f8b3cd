"""``securezone run``: a whole mission from a scenario (paper section 4)."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run(
        scenario: str | None = typer.Argument(
            None,
            help="A built-in scenario (see 'securezone scenarios'; default: biscay) or a .yaml/.toml file.",
        ),
        out: Path = typer.Option(Path("securezone-out"), "--out", help="Output folder."),
        progress: bool | None = typer.Option(
            None,
            "--progress/--no-progress",
            help="Progress bar with the secured fraction (default: on a terminal).",
        ),
        assignments: list[str] | None = typer.Option(
            None, "--set",
            help="Override a scenario key without writing a file: KEY=VALUE, dotted for nested "
            "keys (robots=80, robot.speed_max_mps=1.5, strategy.lookahead=8000); repeatable.",
        ),
        occlusion: bool | None = typer.Option(
            None,
            "--occlusion/--no-occlusion",
            help="Land blocks detection (line of sight); --no-occlusion: the paper's plain disks "
            "(default: the scenario's 'occlusion' key, true unless set).",
        ),
    ) -> None:
        """Sweep a sea with a fleet and prove where no intruder can be.

        Simulates the fleet (strategy, eq. (1) tracking, speed limits), runs the guaranteed
        observer (eq. 2) and the smoother (section 4.2), and writes into --out:
        summary.json, map.png, animation.gif (.mp4 with ffmpeg), frames.png, area.png,
        secure_zone.geojson, tracks.csv, scenario.json and run.json/run.npz.
        """
        from ..io import check_output_folder
        from ..mission.overrides import override
        from ..mission.runner import run_mission
        from ..mission.scenario import resolve_scenario
        from ..units import format_area

        sc = override(resolve_scenario(scenario), assignments or [])
        check_output_folder(out)
        if occlusion is not None:
            sc = sc.model_copy(update={"occlusion": occlusion})
        res = run_mission(sc, out, progress=progress)
        s = res.summary
        frac = s["secured_fraction_final"]
        msg = (f"{sc.name}: {100 * frac:.1f}% of {format_area(s['world_area_km2'] * 1e6)} proven "
               f"secure after {s['duration_s'] / 86400:.2f} days ({s['robots']} robots, "
               f"{s['samples']} samples, "
               f"{s['elapsed_s']:.0f} s, {'line-of-sight' if s.get('occlusion') else 'plain-disk'} "
               f"footprints) -> {out}")
        typer.echo(msg)
        if s.get("tracking_warning"):
            typer.echo(f"securezone: warning: {s['tracking_warning']}", err=True)
