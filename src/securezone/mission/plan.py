"""The planner: before a mission, can the fleet hold closed fronts? (``securezone plan``).

It builds the scenario's world, raster and strategy as :func:`securezone.mission.runner.run_mission`
does, plans the sweep (:meth:`Strategy.reset`) and reports the arithmetic of a closed
chain (:func:`securezone.fleet.strategies.fronts.chain_arithmetic`): the sure radius
``d_eff = d - sqrt(2) h``, the largest spacing ``2 sqrt(d_eff^2 - w^2/4)`` for a waist
``w``, the sampling condition ``(v + vbar) dt < w - 2 h``, and the robots the fronts
need (their longest chains over the spacing, plus one for every inlet a front leaves
behind while it is swept). A plan the fleet cannot hold is refused with an
:class:`~securezone.errors.InputError` that names the fix.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import InputError
from .scenario import Scenario

__all__ = ["plan_scenario", "plan_text"]


def plan_scenario(sc: Scenario) -> dict[str, Any]:
    """Plan ``sc`` without simulating it; the strategy's numbers and the arithmetic.

    Raises
    ------
    InputError
        When the plan cannot hold (too few robots, samples too far apart, ...).
    """
    from ..fleet.strategies import MissionContext, make_strategy
    from ..world.grid import Grid
    from ..world.sea import load_world

    world = load_world(sc.world_spec())
    grid = Grid.covering(world.bounds, sc.cell_m)
    strategy = make_strategy(sc.strategy.name, sc.strategy.params())
    strategy.configure(MissionContext(
        range_m=sc.range_m, cell_m=grid.h, dt_s=sc.dt_s, intruder_speed_mps=sc.intruder_speed_mps,
        speed_max_mps=sc.robot.speed_max_mps, waist_cells=sc.waist_cells,
        position_error_m=sc.position_error_m, scale_min=world.frame.scale_min,
        open_boundary=sc.open_boundary))
    if sc.strategy.name == "barrier":
        raise InputError("securezone plan checks the fronts strategy; the barrier checks its "
                         "arithmetic when the mission starts (securezone run)")
    strategy.reset(world, sc.robots, t0=0.0)
    if strategy.wants_rehearsal:  # lookouts: where the plan leaks, through the observer
        from ..world.grid import rasterize
        from .runner import observer_settings, rehearse, sample_times

        rehearse(strategy, rasterize(grid, world.geometry), observer_settings(sc, world, grid),
                 sample_times(sc, strategy))
    info = strategy.info()
    info["robots"] = sc.robots
    info["world_area_km2"] = world.area / 1e6
    info["sweep_limit_s"] = world.area / (2.0 * sc.robots * sc.range_m * sc.robot.speed_max_mps)
    return info


def plan_text(sc: Scenario, info: dict[str, Any]) -> str:
    """The plan's arithmetic in a few lines."""
    d_eff = info["arithmetic_d_eff"]
    w = info["arithmetic_waist"]
    c = info["spacing_max_m"]
    v = info["advance_speed_mps"]
    need = info["fronts_robots_needed"]
    lines = [
        f"{sc.name}: {info['robots']} robots, d = {sc.range_m / 1e3:g} km, cells {sc.cell_m:g} m, "
        f"dt = {sc.dt_s:g} s, vbar = {sc.intruder_speed_mps:g} m/s",
        f"  sure radius d_eff = d - sqrt(2) h = {d_eff / 1e3:.2f} km; waist w = {w / 1e3:.2f} km; "
        f"spacing c <= 2 sqrt(d_eff² - w²/4) = {c / 1e3:.2f} km",
        f"  sampling: (v + vbar) dt = ({v:.2f} + {sc.intruder_speed_mps:g}) x {sc.dt_s:g} = "
        f"{(v + sc.intruder_speed_mps) * sc.dt_s / 1e3:.2f} km < w - 2 h = "
        f"{(w - 2 * sc.cell_m) / 1e3:.2f} km",
        f"  fronts: up to {info['fronts_max']} at once, {info['splits']} splits; largest gap "
        f"{(info['chain_gap_max_m'] or math.nan) / 1e3:.2f} km",
        f"  robots needed: {need} (the fronts' largest simultaneous need: chains / c) + "
        f"{info.get('sentinels', 0)} sentinels at deep inlets left out of the planning sea "
        f"(opened by {info.get('opening_m', 0) / 1e3:.2f} km)"
        + (f" + {info['cleaners']} cleaners (they look into what leaks behind the fronts)"
           if info.get("cleaners") else "")
        + (f" + {info['lookouts']} lookouts (sent where a rehearsal shows leaks)"
           if info.get("lookouts") else "")
        + f"; fleet {info['robots']}: "
        + ("OK" if need + info.get("sentinels", 0) + info.get("cleaners", 0) + info.get("lookouts", 0)
           <= info["robots"]
           else "NOT ENOUGH"),
        f"  inlets neither seen by the chains nor closed off: {info.get('unguarded_inlets', 0)} "
        f"({info.get('unguarded_inlets_km2', 0.0):.0f} km²)"
        + (": they leak behind the fronts" if info.get("unguarded_inlets") else ""),
        f"  planned chains: widest gap between robots (lags included) "
        f"{(info.get('chain_gap_actual_max_m') or math.nan) / 1e3:.2f} km, open (> c) for "
        f"{(info.get('open_time_s') or 0.0) / 3600:.1f} h of the plan",
        f"  sweep: {info['sweep_time_s'] / 86400:.2f} days (nominal "
        f"{info['nominal_sweep_time_s'] / 86400:.2f}, waiting {100 * info['wait_fraction']:.0f}% of "
        "the time for chains to close); sweep limit "
        f"area / (2 n d V) = {info['sweep_limit_s'] / 86400:.2f} days",
    ]
    look = info.get("lookouts_log")
    if look:
        rounds = look["rounds"]
        lines.append(
            f"  lookouts: {info['lookouts']}; rehearsals of the plan through the observer found "
            + ", ".join(str(r["new_leaks"]) for r in rounds) + " new leak(s) in "
            f"{len(rounds)} round(s); {look['visits']} visits scheduled ({look['visits_late']} late, "
            f"{look['visits_dropped']} dropped: no lookout in time), {look['holding']} held for good")
    for ch in info.get("start_choices", []):
        lines.append(f"    start with {ch['seeds']} seed(s) at {ch['seed_speed_fraction']:g} v: "
                     f"{ch['robots_needed']} robots, {ch['sweep_time_s'] / 86400:.2f} days (nominal)")
    return "\n".join(lines)
