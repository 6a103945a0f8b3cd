"""Missions: scenario files (schema, line-aware loaders), the runner, fleet-sizing sweeps.

- :mod:`.runner`: :class:`Scenario`, :func:`load_scenario`, :func:`run_mission`;
- :mod:`.sweep`: ``securezone sweep`` (cases on dask.distributed).
"""

from .runner import MissionResult, Scenario, load_scenario, resolve_scenario, run_mission

__all__ = ["MissionResult", "Scenario", "load_scenario", "resolve_scenario", "run_mission"]
