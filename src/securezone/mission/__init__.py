"""Missions and the other use cases: scenario files, the runner, observe, static, sweeps.

- :mod:`.runner`: :class:`Scenario`, :func:`load_scenario`, :func:`run_mission`;
- :mod:`.observe`: logged tracks -> the observer (``securezone observe``, the API);
- :mod:`.static`: the static case of eq. (12), raster against codac;
- :mod:`.plan`: ``securezone plan``, the fronts' arithmetic before a mission;
- :mod:`.overrides`: ``--set key=value``;
- :mod:`.sweep`: ``securezone sweep`` (cases on dask.distributed).
"""

from .runner import MissionResult, run_mission
from .scenario import Scenario, load_scenario, resolve_scenario

__all__ = ["MissionResult", "Scenario", "load_scenario", "resolve_scenario", "run_mission"]
