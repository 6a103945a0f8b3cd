"""The strategy interface: (time, fleet state, secure zone) -> reference points.

A strategy decides where each robot should be; the feedback-linearizing controller of
the paper's equation (1) (:func:`securezone.fleet.simulate.step_tracking`) makes the robots
follow. Section 4.3 of the paper combines the observer with one such strategy, the
barrier (a flat ellipse of reference points, :mod:`securezone.fleet.strategies.barrier`); the
paper's conclusion asks for others that use "the shape of the current secure zone", so
the interface hands the current zone to the strategy when it wants it
(:attr:`Strategy.needs_secure_zone`).

Life cycle, as :func:`securezone.mission.runner.run_mission` drives it::

    x = strategy.reset(world, robots, t0=0.0)      # plan; initial (n, 4) states
    if strategy.wants_rehearsal:                   # fronts with lookouts only
        strategy.rehearse(observe, times)          # the plan through the observer
        x = strategy.initial_states(x)
    for each control step t:
        ref = strategy.references(t, known, zone)  # Reference(w, dw, ddw), each (n, 2)
        x = step_tracking(x, t, dt, ref, dynamics, gains)
        at each sample: known[reported] = x[reported]; strategy.report(t, reported, known)
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from ...errors import InputError
from ...world.grid import Grid
from ...world.sea import World
from ..control.tracking import Reference

__all__ = ["MissionContext", "SecureZoneView", "Strategy", "StrategyParamError", "parse_params",
           "parse_points"]

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class SecureZoneView:
    """What a strategy may see of the observer: the guaranteed secure zone at ``t``.

    Attributes
    ----------
    t
        Time of the last observer sample (s).
    grid
        The observer's grid (metric frame of the world).
    secure
        ``grid.shape`` boolean mask of the guaranteed secure cells (inner
        approximation of S, eq. 3).
    fraction
        Secure area divided by the area of O.
    """

    t: float
    grid: Grid
    secure: Array
    fraction: float


@dataclass(frozen=True)
class MissionContext:
    """What a mission tells its strategy before planning (:meth:`Strategy.configure`).

    Attributes
    ----------
    range_m
        Detection range ``d`` (eq. 11).
    cell_m
        Observer cell ``h``.
    dt_s
        Observer sample period.
    intruder_speed_mps
        ``vbar`` (eq. 13).
    speed_max_mps
        The robots' top speed.
    waist_cells
        Thickness (cells) the overlaps of neighbouring disks must have.
    position_error_m
        Bound on each robot's position error.
    scale_min
        Smallest length scale factor of the world's metric frame.
    open_boundary
        Whether intruders may enter through the world's mouth.
    """

    range_m: float
    cell_m: float
    dt_s: float
    intruder_speed_mps: float
    speed_max_mps: float
    waist_cells: float = 5.0
    position_error_m: float = 0.0
    scale_min: float = 1.0
    open_boundary: bool = False


class Strategy(abc.ABC):
    """A fleet strategy: reference points for every robot at any time.

    Subclasses set :attr:`name`, implement :meth:`reset` (plan the mission, return the
    initial states) and :meth:`references` (the points at time ``t`` with their first two
    time derivatives, as equation (1) needs them). :meth:`info` and :meth:`curve` are
    optional, for summaries and drawings.
    """

    #: Registry name (scenario files say ``strategy: {name: ...}``).
    name: ClassVar[str] = "strategy"
    #: Whether :meth:`references` uses the secure zone; when false the mission runner
    #: passes ``None`` and may run the observer after the fleet (cheaper).
    needs_secure_zone: ClassVar[bool] = False

    def configure(self, context: MissionContext) -> None:
        """Take what the mission knows (sensor, raster, sampling) before :meth:`reset`.

        The default ignores it (a strategy whose parameters say everything).
        """
        return None

    @abc.abstractmethod
    def reset(self, world: World, robots: int, *, t0: float = 0.0) -> Array:
        """Plan the mission over ``world`` for ``robots`` robots starting at ``t0``.

        Returns
        -------
        numpy.ndarray
            ``(robots, 4)`` initial states ``x, y, theta, v`` (metric frame of ``world``).

        Raises
        ------
        securezone.errors.InputError
            If the plan is impossible with these robots (the message says what to change).
        """

    @abc.abstractmethod
    def references(
        self, t: float, fleet_state: Array, secure_zone: SecureZoneView | None = None
    ) -> Reference:
        """Reference points ``w_i(t)``, ``w_i'(t)``, ``w_i''(t)`` for every robot.

        Parameters
        ----------
        t
            Time (s).
        fleet_state
            ``(n, 4)`` the last *reported* states (:meth:`report`): a strategy never
            reads the true state of a robot that did not report.
        secure_zone
            The current guaranteed secure zone, or ``None`` when
            :attr:`needs_secure_zone` is false.
        """

    def report(self, t: float, reported: Array, fleet_state: Array) -> None:
        """The fleet's reports at sample time ``t`` (called once a sample, before the
        next :meth:`references`).

        Parameters
        ----------
        t
            Sample time (s).
        reported
            ``(n,)`` booleans: robot ``i`` reported at ``t`` (a stopped or silent robot
            did not, :mod:`securezone.fleet.failures`).
        fleet_state
            ``(n, 4)`` last reported states (a robot that did not report keeps its last
            report): the same rows :meth:`references` receives until the next sample.

        The default ignores them (an open-loop plan).
        """
        return None

    @property
    def duration(self) -> float | None:
        """The time the plan needs after ``t0`` (s), if it has an end; else ``None``."""
        return None

    def info(self) -> dict[str, Any]:
        """Numbers describing the plan (JSON-serializable), for ``summary.json``."""
        return {"name": self.name}

    def curve(self, t: float) -> Array | None:
        """A polyline ``(K, 2)`` to draw at time ``t`` (the barrier), or ``None``."""
        return None


class StrategyParamError(InputError):
    """A bad strategy parameter; :attr:`key` names it (``None``: the strategy's name)."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


def parse_points(key: str, value: Any, count: int | None = None) -> tuple[tuple[float, float], ...]:
    """A scenario's list of ``[x, y]`` points (``count`` of them when given)."""
    try:
        pts = tuple((float(p[0]), float(p[1])) for p in value)
        if any(len(p) != 2 for p in value):
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise StrategyParamError(f"{key} must be a list of [x, y] points", key) from None
    if count is not None and len(pts) != count:
        raise StrategyParamError(f"{key} must have {count} points", key)
    return pts


def parse_params(ptype: type, params: dict[str, Any], name: str) -> Any:
    """The parameter dataclass ``ptype`` from a scenario mapping: unknown keys refused,
    numbers checked (a strategy converts its own structured values before calling)."""
    known = {f.name: f for f in fields(ptype)}
    bad = sorted(set(params) - set(known))
    if bad:
        raise StrategyParamError(
            f"unknown parameter {bad[0]!r} for strategy {name!r} (known: {', '.join(sorted(known))})",
            bad[0],
        )
    params = dict(params)
    for key, value in list(params.items()):
        if value is not None and known[key].type in ("float", "float | None"):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise StrategyParamError(f"{key} must be a number, got {value!r}", key)
            params[key] = float(value)
    try:
        return ptype(**params)
    except InputError as e:
        key = next((k for k in params if f" {k} " in f" {e} "), None)
        raise StrategyParamError(str(e), key) from None
