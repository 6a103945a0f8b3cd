"""``securezone scenarios``: the built-in missions."""

from __future__ import annotations

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("scenarios")
    def scenarios(
        show: str | None = typer.Option(None, "--show", help="Print the file of this built-in scenario."),
    ) -> None:
        """List the built-in scenarios of 'securezone run' (or print one with --show)."""
        from ..errors import InputError
        from ..mission.scenario import builtin_scenarios, load_scenario

        found = builtin_scenarios()
        if show is not None:
            if show not in found:
                raise InputError(f"unknown scenario {show!r}: choose one of {', '.join(found)}")
            typer.echo(found[show].read_text(), nl=False)
            return
        width = max(len(k) for k in found)
        for name, path in found.items():
            sc = load_scenario(path)
            dur = "auto" if sc.duration_s == "auto" else f"{sc.duration_s / 86400:g} d"
            typer.echo(f"{name:<{width}}  {sc.robots} robots, d = {sc.range_m / 1e3:g} km, "
                       f"v̄ = {sc.intruder_speed_mps:g} m/s, cells {sc.cell_m / 1e3:g} km, "
                       f"duration {dur}: {sc.description}")
