"""``securezone plan``: can the fleet hold closed fronts? (before a mission)."""

from __future__ import annotations

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("plan")
    def plan(
        scenario: str | None = typer.Argument(
            None, help="A built-in scenario (default: biscay) or a .yaml/.toml file."),
    ) -> None:
        """Plan a fronts mission and print the arithmetic of its closed chains.

        Refuses (exit 2) a plan the fleet cannot hold, naming the fix: more robots, or a
        shorter sample period.
        """
        from ..mission.plan import plan_scenario, plan_text
        from ..mission.scenario import resolve_scenario

        sc = resolve_scenario(scenario)
        typer.echo(plan_text(sc, plan_scenario(sc)))
