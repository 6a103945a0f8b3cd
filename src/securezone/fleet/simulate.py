"""Runners for the fleet scenarios of the paper's section 2, and a general tracker.

Every runner returns a :class:`Simulation`: sample times ``(T,)``, states ``(T, n, k)``
and, where there are any, setpoints ``(T, n, 2)``. Scenarios, with the paper's defaults:

* :func:`simulate_flocking` (section 2.1, figure 1): ``m = 20`` unit-speed unicycles from a
  random start in one zone of the world;
* :func:`simulate_circle` (section 2.2): ``m = 20`` robots on the unit circle, ``a = 0.1``;
* :func:`simulate_ellipse` (section 2.2, figure 2): the moving ellipse ``w = R D c``;
* :func:`simulate_convoy` (section 2.3, figure 3): a leader on ``(20 sin 0.1t, 5 cos 0.1t)``
  and 6 followers 5 m apart along its path.

For missions and strategies
---------------------------
:func:`step_tracking` advances any fleet of 4-state unicycles (optionally with speed,
turn-rate and acceleration limits) by one step toward references ``w_i(t), w_i', w_i''``
given either as a function ``t -> Reference`` or as a :class:`Reference` snapshot (held
to second order over the step); :func:`simulate_tracking` runs it over a horizon.

The integrator is RK4 with sub-steps of at most :data:`MAX_SUBSTEP` seconds, the
controller evaluated at every stage (continuous feedback).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .control.convoy import (
    ConvoyParams,
    convoy_control,
    convoy_history_init,
    convoy_history_update,
    convoy_targets,
    leader_reference,
)
from .control.flocking import FlockingParams, flocking_control
from .control.formation import (
    MatrixPath,
    VectorPath,
    circle_setpoints,
    moving_ellipse_setpoints,
    paper_rotation,
    paper_stretch,
)
from .control.tracking import Reference, ReferenceFn, TrackingGains, feedback_linearization
from .dynamics import Dynamics, Unicycle, UnitUnicycle, UnitUnicycleParams, rk4_step

__all__ = [
    "MAX_SUBSTEP",
    "SCENARIOS",
    "Simulation",
    "random_fleet",
    "substeps_for",
    "step_tracking",
    "simulate_tracking",
    "simulate_flocking",
    "simulate_circle",
    "simulate_ellipse",
    "simulate_convoy",
    "run_scenario",
]

Array = np.ndarray
#: ``callback(step, nsteps)`` after each sample step (progress bars).
Progress = Callable[[int, int], None]

#: Longest RK4 sub-step (s): the paper's figures were reproduced with RK4 at 0.01 s.
MAX_SUBSTEP = 0.01

#: The command's scenarios with their default robot count and duration (s).
SCENARIOS: dict[str, dict[str, float]] = {
    "flocking": {"robots": 20, "duration": 100.0},
    "circle": {"robots": 20, "duration": 2 * math.pi / 0.1},
    "ellipse": {"robots": 20, "duration": 2 * math.pi / 0.1},
    "convoy": {"robots": 6, "duration": 100.0},
}


@dataclass(frozen=True, eq=False)
class Simulation:
    """The result of a fleet run.

    Attributes
    ----------
    scenario
        Name of the scenario (``"flocking"``, ``"circle"``, ``"ellipse"``, ``"convoy"``,
        ``"tracking"``).
    times
        ``(T,)`` sample times (s).
    states
        ``(T, n, k)`` states; the columns are :attr:`state_names`.
    state_names
        ``("x", "y", "theta")`` (flocking) or ``("x", "y", "theta", "v")``.
    setpoints
        ``(T, n, 2)`` the point each robot was tracking at each sample, or ``None``
        (flocking). Convoy: row 0 is the leader's ``â(t)``, row ``i`` the stored state
        that follower ``i`` tracks.
    curve
        Optional ``t -> (K, 2)`` polyline of the formation at time ``t`` (the circle, the
        ellipse, the leader's planned path), for drawing.
    info
        The parameters used.
    """

    scenario: str
    times: Array
    states: Array
    state_names: tuple[str, ...]
    setpoints: Array | None = None
    curve: Callable[[float], Array] | None = field(default=None, compare=False)
    info: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def positions(self) -> Array:
        """``(T, n, 2)`` positions."""
        return self.states[:, :, :2]

    @property
    def headings(self) -> Array:
        """``(T, n)`` headings (unwrapped, as integrated)."""
        return self.states[:, :, 2]

    @property
    def speeds(self) -> Array:
        """``(T, n)`` speeds (the constant speed of the flocking model, if 3 states)."""
        if self.states.shape[2] >= 4:
            return self.states[:, :, 3]
        return np.full(self.states.shape[:2], float(self.info.get("speed", 1.0)))


def substeps_for(dt: float, max_substep: float = MAX_SUBSTEP) -> int:
    """Number of RK4 sub-steps so that each is at most ``max_substep`` long."""
    return max(1, int(math.ceil(dt / max_substep - 1e-9)))


def _nsteps(duration: float, dt: float) -> int:
    if not (duration > 0 and dt > 0 and math.isfinite(duration) and math.isfinite(dt)):
        raise ValueError(f"duration ({duration}) and dt ({dt}) must be positive and finite")
    return max(1, int(round(duration / dt)))


def random_fleet(
    rng: np.random.Generator,
    m: int,
    box: tuple[float, float, float, float],
    speed: tuple[float, float] | None = (0.5, 1.5),
) -> Array:
    """Random initial states: positions uniform in ``box = (x0, x1, y0, y1)``, headings
    uniform in ``(-π, π]``, and speeds uniform in ``speed`` (``None``: 3 states)."""
    x0, x1, y0, y1 = box
    cols = [rng.uniform(x0, x1, m), rng.uniform(y0, y1, m), rng.uniform(-np.pi, np.pi, m)]
    if speed is not None:
        cols.append(rng.uniform(speed[0], speed[1], m))
    return np.column_stack(cols)


# ---------------------------------------------------------------- general tracking
def _as_reference_fn(reference: Reference | ReferenceFn, t: float) -> ReferenceFn:
    if isinstance(reference, Reference):
        return lambda s: reference.extrapolate(s - t)
    return reference


def step_tracking(
    x: Array,
    t: float,
    dt: float,
    reference: Reference | ReferenceFn,
    dynamics: Dynamics | None = None,
    gains: TrackingGains | None = None,
    substeps: int | None = None,
) -> Array:
    """Advance a fleet of 4-state unicycles by ``dt`` toward references (equation (1)).

    Parameters
    ----------
    x
        ``(n, 4)`` states ``x, y, theta, v`` at ``t``.
    t, dt
        Start time and step.
    reference
        ``t -> Reference`` (evaluated at every RK4 stage), or a :class:`Reference`
        snapshot at ``t`` extrapolated to second order over the step
        (:meth:`Reference.extrapolate`) - what a strategy that plans once a step gives.
    dynamics
        The model, default :class:`~securezone.fleet.dynamics.Unicycle` (unlimited). Pass
        ``Unicycle(UnicycleParams(speed_max=...))`` for a speed limit.
    gains
        Equation (1)'s gains by default.
    substeps
        RK4 sub-steps; default so that each is at most :data:`MAX_SUBSTEP`.

    Returns
    -------
    numpy.ndarray
        ``(n, 4)`` states at ``t + dt``.
    """
    dyn = dynamics or Unicycle()
    p = dyn.params
    sub = substeps or substeps_for(dt)
    if type(dyn) is Unicycle and isinstance(reference, Reference):
        # the strategies' case: each robot's loop on its own, compiled (same arithmetic)
        from .compiled import tracking_rk4

        return tracking_rk4(x, t, dt, reference, p, gains or TrackingGains(), sub)
    ref_fn = _as_reference_fn(reference, t)

    def fun(s: float, xs: Array) -> Array:
        r = ref_fn(s)
        trig = (np.cos(xs[:, 2]), np.sin(xs[:, 2]))  # shared by equation (1) and f
        u = feedback_linearization(xs, r.w, r.dw, r.ddw, gains, trig)
        return dyn.f(s, xs, u, p, trig=trig)

    return rk4_step(fun, t, x, dt, sub, lambda xs: dyn.project(xs, p))


def simulate_tracking(
    x0: Array,
    reference: ReferenceFn,
    duration: float,
    dt: float = 0.05,
    t0: float = 0.0,
    dynamics: Dynamics | None = None,
    gains: TrackingGains | None = None,
    substeps: int | None = None,
    callback: Progress | None = None,
    scenario: str = "tracking",
    curve: Callable[[float], Array] | None = None,
    info: dict[str, Any] | None = None,
) -> Simulation:
    """Run :func:`step_tracking` from ``x0`` over ``duration`` with references ``reference``.

    Parameters
    ----------
    x0
        ``(n, 4)`` initial states.
    reference
        ``t -> Reference`` with ``n`` points (robot ``i`` tracks point ``i``).
    duration, dt, t0
        Samples at ``t0 + j dt``, ``j = 0..round(duration / dt)``.
    dynamics, gains, substeps
        As in :func:`step_tracking`.
    callback
        ``callback(step, nsteps)`` after each step.
    scenario, curve, info
        Stored in the result.
    """
    n = _nsteps(duration, dt)
    sub = substeps or substeps_for(dt)
    x = np.asarray(x0, float)
    times = t0 + dt * np.arange(n + 1)
    states = np.empty((n + 1, *x.shape))
    setpoints = np.empty((n + 1, x.shape[0], 2))
    states[0] = x
    setpoints[0] = reference(float(times[0])).w
    for j in range(n):
        x = step_tracking(x, float(times[j]), dt, reference, dynamics, gains, sub)
        states[j + 1] = x
        setpoints[j + 1] = reference(float(times[j + 1])).w
        if callback is not None:
            callback(j + 1, n)
    return Simulation(
        scenario=scenario,
        times=times,
        states=states,
        state_names=Unicycle.state_names,
        setpoints=setpoints,
        curve=curve,
        info=dict(info or {}, dt=dt, substeps=sub),
    )


# ---------------------------------------------------------------------- scenarios
def simulate_flocking(
    m: int = 20,
    duration: float = 100.0,
    dt: float = 0.05,
    seed: int = 0,
    params: FlockingParams | None = None,
    zone: float = 10.0,
    speed: float = 1.0,
    substeps: int | None = None,
    callback: Progress | None = None,
) -> Simulation:
    """Flocking of ``m`` unit-speed unicycles (section 2.1, figure 1).

    Parameters
    ----------
    m
        Number of robots.
    duration, dt
        Horizon and sample step (s).
    seed
        Seed of the random start: positions uniform in ``[-zone, zone]²`` (the same zone
        of the world), headings uniform.
    params
        :class:`~securezone.fleet.control.flocking.FlockingParams` (α, β, heading gain).
    zone
        Half-width of the start zone.
    speed
        The constant speed (1 in the paper).
    """
    p = params or FlockingParams()
    dyn = UnitUnicycle(UnitUnicycleParams(speed=speed))
    rng = np.random.default_rng(seed)
    x0 = random_fleet(rng, m, (-zone, zone, -zone, zone), speed=None)
    n = _nsteps(duration, dt)
    sub = substeps or substeps_for(dt)

    def fun(t: float, x: Array) -> Array:
        return dyn.f(t, x, flocking_control(t, x, p))

    x = x0
    times = dt * np.arange(n + 1)
    states = np.empty((n + 1, m, 3))
    states[0] = x
    for j in range(n):
        x = rk4_step(fun, float(times[j]), x, dt, sub)
        states[j + 1] = x
        if callback is not None:
            callback(j + 1, n)
    return Simulation(
        scenario="flocking",
        times=times,
        states=states,
        state_names=UnitUnicycle.state_names,
        info={"seed": seed, "alpha": p.alpha, "beta": p.beta, "speed": speed, "dt": dt,
              "substeps": sub, "zone": zone},
    )


def _ring(n: int = 200) -> Array:
    phi = np.linspace(0.0, 2.0 * np.pi, n)
    return np.column_stack([np.cos(phi), np.sin(phi)])


def simulate_circle(
    m: int = 20,
    duration: float = 2 * math.pi / 0.1,
    dt: float = 0.05,
    seed: int = 0,
    a: float = 0.1,
    radius: float = 1.0,
    gains: TrackingGains | None = None,
    dynamics: Dynamics | None = None,
    spread: float = 3.0,
    substeps: int | None = None,
    callback: Progress | None = None,
) -> Simulation:
    """Robot ``i`` tracks ``c_i(t) = r (cos(at + 2iπ/m), sin(at + 2iπ/m))`` (section 2.2).

    Random start from ``seed``: positions uniform in ``[-spread, spread]²``, headings
    uniform, speeds uniform in ``[0.5, 1.5]``.
    """
    rng = np.random.default_rng(seed)
    x0 = random_fleet(rng, m, (-spread, spread, -spread, spread))
    return simulate_tracking(
        x0,
        lambda t: circle_setpoints(t, m, a, radius),
        duration,
        dt,
        dynamics=dynamics,
        gains=gains,
        substeps=substeps,
        callback=callback,
        scenario="circle",
        curve=lambda t: radius * _ring(),
        info={"seed": seed, "a": a, "radius": radius},
    )


def simulate_ellipse(
    m: int = 20,
    duration: float = 2 * math.pi / 0.1,
    dt: float = 0.05,
    seed: int = 0,
    a: float = 0.1,
    rotation_path: MatrixPath | None = None,
    stretch_path: MatrixPath | None = None,
    center_path: VectorPath | None = None,
    gains: TrackingGains | None = None,
    dynamics: Dynamics | None = None,
    box: tuple[float, float, float, float] = (-40.0, 40.0, -30.0, 30.0),
    substeps: int | None = None,
    callback: Progress | None = None,
) -> Simulation:
    """The moving ellipse ``w_i = R(t) D(t) c_i(t)`` (section 2.2, figure 2).

    Defaults: ``R`` the rotation by ``a t``, ``D = diag(20 + 15 sin(at), 20)``, ``a = 0.1``,
    ``m = 20``; random start from ``seed`` with positions uniform in ``box``, headings
    uniform and speeds uniform in ``[0.5, 1.5]``.
    """
    Rf = rotation_path or paper_rotation(a)
    Df = stretch_path or paper_stretch(a)
    rng = np.random.default_rng(seed)
    x0 = random_fleet(rng, m, box)

    def ref(t: float) -> Reference:
        return moving_ellipse_setpoints(t, m, a, Rf, Df, center_path)

    def curve(t: float) -> Array:
        R, D = Rf(t)[0], Df(t)[0]
        pts = _ring() @ (R @ D).T
        return pts + (center_path(t)[0] if center_path is not None else 0.0)

    return simulate_tracking(
        x0, ref, duration, dt, dynamics=dynamics, gains=gains, substeps=substeps,
        callback=callback, scenario="ellipse", curve=curve, info={"seed": seed, "a": a},
    )


def simulate_convoy(
    followers: int = 6,
    duration: float = 100.0,
    dt: float = 0.05,
    seed: int = 0,
    params: ConvoyParams | None = None,
    prefill: bool = True,
    dynamics: Dynamics | None = None,
    x0: Array | None = None,
    substeps: int | None = None,
    callback: Progress | None = None,
) -> Simulation:
    """The convoy of section 2.3 (figure 3): robot 0 leads, robot ``i`` is follower ``i``.

    Parameters
    ----------
    followers
        Number ``m`` of followers (the paper: 6); overrides ``params.followers``.
    duration, dt, seed
        Horizon, sample step, seed of the random start (positions uniform in
        ``[-Lx, Lx] x [-2 Ly, 2 Ly]``, headings uniform, speeds in ``[0.5, 1.5]``).
    params
        :class:`~securezone.fleet.control.convoy.ConvoyParams` (ω, Lx, Ly, d, ds, gains).
    prefill
        Fill the history with the leader's planned path before ``t = 0`` (as if it had
        been driving it), so that the followers line up behind it from the start; without
        it they gather at the leader's start point until it has gone ``d i`` metres.
    dynamics
        The model (default unlimited :class:`~securezone.fleet.dynamics.Unicycle`).
    x0
        Initial ``(m + 1, 4)`` states instead of the random start.
    substeps
        RK4 sub-steps per sample (the history is updated after each); default so that
        each is at most :data:`MAX_SUBSTEP`.

    One function because the convoy's leader, odometer and followers share one time loop
    (section 2.3); each step is a few vectorized lines.
    """
    base = params or ConvoyParams()
    p = replace(base, followers=followers)
    dyn = dynamics or Unicycle()
    n = _nsteps(duration, dt)
    sub = substeps or substeps_for(dt)
    h = dt / sub
    if x0 is None:
        rng = np.random.default_rng(seed)
        x = random_fleet(rng, followers + 1, (-p.Lx, p.Lx, -2 * p.Ly, 2 * p.Ly))
    else:
        x = np.asarray(x0, float)

    def ref(t: float) -> Reference:
        return leader_reference(t, p)

    hist = convoy_history_init(x[0], p, ref if prefill else None, 0.0)
    times = dt * np.arange(n + 1)
    states = np.empty((n + 1, followers + 1, 4))
    setpoints = np.empty((n + 1, followers + 1, 2))

    def record(j: int, t: float) -> None:
        states[j] = x
        setpoints[j, 0] = ref(t).w[0]
        setpoints[j, 1:] = convoy_targets(hist, p)[0]

    record(0, 0.0)
    for j in range(n):
        for k in range(sub):
            t = float(times[j]) + k * h
            hk = hist

            def fun(s: float, xs: Array, hk=hk) -> Array:
                return dyn.f(s, xs, convoy_control(s, xs, hk, p))

            x_new = rk4_step(fun, t, x, h, 1, dyn.project)
            hist = convoy_history_update(hist, x[0], x_new[0], h)
            x = x_new
        record(j + 1, float(times[j + 1]))
        if callback is not None:
            callback(j + 1, n)

    def curve(t: float) -> Array:
        phi = np.linspace(0.0, 2 * np.pi, 200)
        return np.column_stack([p.Lx * np.sin(phi), p.Ly * np.cos(phi)])

    return Simulation(
        scenario="convoy",
        times=times,
        states=states,
        state_names=Unicycle.state_names,
        setpoints=setpoints,
        curve=curve,
        info={"seed": seed, "followers": followers, "spacing": p.spacing, "ds": p.ds,
              "omega": p.omega, "Lx": p.Lx, "Ly": p.Ly, "dt": dt, "substeps": sub,
              "prefill": prefill},
    )


def run_scenario(
    name: str,
    robots: int | None = None,
    duration: float | None = None,
    dt: float = 0.05,
    seed: int = 0,
    callback: Progress | None = None,
) -> Simulation:
    """Run one of :data:`SCENARIOS` with the paper's defaults (what ``securezone simulate``
    does). For the convoy, ``robots`` is the number of followers (the paper's ``m``)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    d = SCENARIOS[name]
    m = int(d["robots"] if robots is None else robots)
    T = float(d["duration"] if duration is None else duration)
    if name == "flocking":
        return simulate_flocking(m, T, dt, seed, callback=callback)
    if name == "circle":
        return simulate_circle(m, T, dt, seed, callback=callback)
    if name == "ellipse":
        return simulate_ellipse(m, T, dt, seed, callback=callback)
    return simulate_convoy(m, T, dt, seed, callback=callback)
