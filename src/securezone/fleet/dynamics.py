"""Fleet dynamics of the paper's section 2, vectorized over robots, and a shared RK4.

Conventions
-----------
* A fleet state is an ``(n, k)`` array: one row per robot, one column per named state
  (:attr:`Dynamics.state_names`). Inputs are ``(n, p)`` arrays
  (:attr:`Dynamics.input_names`).
* The right-hand side follows the python-control convention ``f(t, x, u, params)``;
  ``params`` is a frozen dataclass (``None`` means the model's defaults).
* A model is a tiny class in the style of ``hj_reachability``'s ``Dynamics``: the base
  class owns the public methods and subclasses fill in hook methods
  (:meth:`Dynamics._rhs`, :meth:`Dynamics._saturate`, :meth:`Dynamics._project`).
* Time integration is one fixed-step classical Runge-Kutta scheme (:func:`rk4_step`,
  :func:`integrate`) with optional sub-steps, applied to a closed-loop right-hand side
  ``fun(t, x) -> dx/dt`` on ``(n, k)`` arrays (build one with :func:`closed_loop`).
  Nothing loops over robots in Python.

Models
------
:class:`UnitUnicycle`
    Section 2.1 (flocking): ``x' = cos θ, y' = sin θ, θ' = u``.
:class:`Unicycle`
    Sections 2.2-2.3 (chain, ellipse, convoy):
    ``x1' = x4 cos x3, x2' = x4 sin x3, x3' = u1, x4' = u2``, with optional limits on
    the speed ``x4``, the turn rate ``u1`` and the acceleration ``u2`` (a real AUV has
    them; the defaults are the paper's: unlimited).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

__all__ = [
    "Dynamics",
    "UnitUnicycle",
    "UnitUnicycleParams",
    "Unicycle",
    "UnicycleParams",
    "closed_loop",
    "rk4_step",
    "integrate",
    "wrap_angle",
]

Array = np.ndarray
RHS = Callable[[float, Array], Array]


def wrap_angle(a: Array | float) -> Array:
    """Wrap angles to ``(-π, π]``.

    Parameters
    ----------
    a
        Angles in radians, any shape.

    Returns
    -------
    numpy.ndarray
        ``a`` shifted by multiples of 2π into ``(-π, π]``.
    """
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi  # [-π, π)
    return np.where(w == -np.pi, np.pi, w)


class Dynamics:
    """Base class of fleet models ``f(t, x, u, params)`` on ``(n, k)`` arrays.

    Subclasses set :attr:`state_names`, :attr:`input_names`, :attr:`params_type` and
    implement :meth:`_rhs`; they may override :meth:`_saturate` (input limits, applied
    inside :meth:`f`) and :meth:`_project` (state limits, applied by the integrator
    after each sub-step).

    Parameters
    ----------
    params
        Default parameters of this model (an instance of :attr:`params_type`);
        ``None`` uses ``params_type()``.
    """

    state_names: ClassVar[tuple[str, ...]] = ()
    input_names: ClassVar[tuple[str, ...]] = ()
    params_type: ClassVar[type] = type(None)

    def __init__(self, params: Any = None):
        self.params = self.params_type() if params is None else params

    # -- public API ----------------------------------------------------------------
    @property
    def nstates(self) -> int:
        """Number of states ``k``."""
        return len(self.state_names)

    @property
    def ninputs(self) -> int:
        """Number of inputs ``p``."""
        return len(self.input_names)

    def index(self, name: str) -> int:
        """Column of the state or input called ``name``."""
        if name in self.state_names:
            return self.state_names.index(name)
        if name in self.input_names:
            return self.input_names.index(name)
        raise KeyError(f"{type(self).__name__} has no state or input named {name!r}")

    def f(
        self,
        t: float,
        x: Array,
        u: Array,
        params: Any = None,
        *,
        trig: tuple[Array, Array] | None = None,
    ) -> Array:
        """Right-hand side ``dx/dt = f(t, x, u, params)`` (python-control convention).

        Parameters
        ----------
        t
            Time (s).
        x
            States, shape ``(n, k)``.
        u
            Inputs, shape ``(n, p)``; saturated by the model's limits first.
        params
            Model parameters; ``None`` uses :attr:`params`.
        trig
            Optional ``(cos θ, sin θ)`` of the heading column, when the caller (a
            controller evaluated on the same ``x``) has computed them already; models
            without a heading ignore it.

        Returns
        -------
        numpy.ndarray
            ``dx/dt``, shape ``(n, k)``.
        """
        p = self.params if params is None else params
        x = np.asarray(x, dtype=float)
        u = self._saturate(x, np.asarray(u, dtype=float), p)
        return self._rhs(t, x, u, p, trig)

    def saturate(self, x: Array, u: Array, params: Any = None) -> Array:
        """The inputs the actuators actually apply (the model's input limits)."""
        p = self.params if params is None else params
        return self._saturate(np.asarray(x, float), np.asarray(u, float), p)

    def project(self, x: Array, params: Any = None) -> Array:
        """Bring states back inside the model's state limits (after an RK4 sub-step)."""
        p = self.params if params is None else params
        return self._project(np.asarray(x, float), p)

    # -- hooks ---------------------------------------------------------------------
    def _rhs(
        self, t: float, x: Array, u: Array, params: Any, trig: tuple[Array, Array] | None
    ) -> Array:
        raise NotImplementedError

    def _saturate(self, x: Array, u: Array, params: Any) -> Array:
        return u

    def _project(self, x: Array, params: Any) -> Array:
        return x


@dataclass(frozen=True)
class UnitUnicycleParams:
    """Parameters of :class:`UnitUnicycle` (section 2.1).

    Attributes
    ----------
    speed
        The constant forward speed; 1 in the paper.
    turn_rate_max
        Bound on ``|u|`` (rad/s); ``inf`` (the paper) means unlimited.
    """

    speed: float = 1.0
    turn_rate_max: float = math.inf


class UnitUnicycle(Dynamics):
    """The constant-speed unicycle of the paper's section 2.1 (flocking).

    ``x' = v cos θ, y' = v sin θ, θ' = u`` with ``v = 1`` in the paper.
    States ``(x, y, theta)``, input ``(u,)``.
    """

    state_names = ("x", "y", "theta")
    input_names = ("u",)
    params_type = UnitUnicycleParams

    def _rhs(
        self, t: float, x: Array, u: Array, params: UnitUnicycleParams, trig=None
    ) -> Array:
        c, s = (np.cos(x[:, 2]), np.sin(x[:, 2])) if trig is None else trig
        out = np.empty_like(x)
        out[:, 0] = params.speed * c
        out[:, 1] = params.speed * s
        out[:, 2] = u[:, 0]
        return out

    def _saturate(self, x: Array, u: Array, params: UnitUnicycleParams) -> Array:
        if math.isinf(params.turn_rate_max):
            return u
        return np.clip(u, -params.turn_rate_max, params.turn_rate_max)


@dataclass(frozen=True)
class UnicycleParams:
    """Limits of :class:`Unicycle`; the defaults are the paper's (unlimited).

    Attributes
    ----------
    speed_min, speed_max
        Bounds on the speed ``x4`` (m/s). The integrator keeps ``x4`` in
        ``[speed_min, speed_max]`` and the model refuses accelerations that push it out.
    turn_rate_max
        Bound on ``|u1|`` (rad/s).
    accel_max
        Bound on ``|u2|`` (m/s²).
    """

    speed_min: float = -math.inf
    speed_max: float = math.inf
    turn_rate_max: float = math.inf
    accel_max: float = math.inf

    def __post_init__(self) -> None:
        if not self.speed_min <= self.speed_max:
            raise ValueError(f"speed_min {self.speed_min} > speed_max {self.speed_max}")
        if self.turn_rate_max <= 0 or self.accel_max <= 0:
            raise ValueError("turn_rate_max and accel_max must be positive")

    @property
    def limited(self) -> bool:
        """Whether any limit is finite."""
        return not all(
            math.isinf(v)
            for v in (self.speed_min, self.speed_max, self.turn_rate_max, self.accel_max)
        )


class Unicycle(Dynamics):
    """The 4-state unicycle of the paper's sections 2.2 and 2.3.

    ``x1' = x4 cos x3, x2' = x4 sin x3, x3' = u1, x4' = u2``: position ``(x1, x2)``,
    heading ``x3``, speed ``x4``. States ``(x, y, theta, v)``, inputs ``(u1, u2)``
    (turn rate, acceleration), limits in :class:`UnicycleParams`.
    """

    state_names = ("x", "y", "theta", "v")
    input_names = ("u1", "u2")
    params_type = UnicycleParams

    def _rhs(self, t: float, x: Array, u: Array, params: UnicycleParams, trig=None) -> Array:
        c, s = (np.cos(x[:, 2]), np.sin(x[:, 2])) if trig is None else trig
        v = x[:, 3]
        if not (math.isinf(params.speed_min) and math.isinf(params.speed_max)):
            # an RK4 stage may step past a speed bound: the robot still moves at the bound
            v = np.clip(v, params.speed_min, params.speed_max)
        out = np.empty_like(x)
        out[:, 0] = v * c
        out[:, 1] = v * s
        out[:, 2] = u[:, 0]
        out[:, 3] = u[:, 1]
        return out

    def _saturate(self, x: Array, u: Array, params: UnicycleParams) -> Array:
        if not params.limited:
            return u
        u1 = np.clip(u[:, 0], -params.turn_rate_max, params.turn_rate_max)
        u2 = np.clip(u[:, 1], -params.accel_max, params.accel_max)
        v = x[:, 3]
        # at a speed bound, refuse the acceleration that would push through it
        u2 = np.where(v >= params.speed_max, np.minimum(u2, 0.0), u2)
        u2 = np.where(v <= params.speed_min, np.maximum(u2, 0.0), u2)
        return np.stack([u1, u2], axis=1)

    def _project(self, x: Array, params: UnicycleParams) -> Array:
        if math.isinf(params.speed_min) and math.isinf(params.speed_max):
            return x
        x = x.copy()
        np.clip(x[:, 3], params.speed_min, params.speed_max, out=x[:, 3])
        return x


def closed_loop(
    dynamics: Dynamics,
    controller: Callable[[float, Array], Array],
    params: Any = None,
) -> RHS:
    """The closed-loop right-hand side ``x' = f(t, x, k(t, x), params)``.

    The controller is evaluated at every Runge-Kutta stage (continuous feedback), which
    is what makes the tracking error of equation (1) decay to round-off.

    Parameters
    ----------
    dynamics
        The fleet model.
    controller
        ``k(t, x) -> u`` on ``(n, k)`` states, returning ``(n, p)`` inputs.
    params
        Model parameters; ``None`` uses ``dynamics.params``.
    """
    p = dynamics.params if params is None else params

    def fun(t: float, x: Array) -> Array:
        return dynamics.f(t, x, controller(t, x), p)

    return fun


def rk4_step(
    fun: RHS,
    t: float,
    x: Array,
    dt: float,
    substeps: int = 1,
    project: Callable[[Array], Array] | None = None,
) -> Array:
    """Advance ``x' = fun(t, x)`` by ``dt`` with classical RK4 in ``substeps`` sub-steps.

    Parameters
    ----------
    fun
        Right-hand side on ``(n, k)`` arrays.
    t
        Start time.
    x
        States at ``t``, shape ``(n, k)`` (any shape works).
    dt
        Step length; each sub-step is ``dt / substeps``.
    substeps
        Number of RK4 sub-steps (≥ 1).
    project
        Optional map applied after each sub-step (state limits).

    Returns
    -------
    numpy.ndarray
        States at ``t + dt``.
    """
    if substeps < 1:
        raise ValueError("substeps must be >= 1")
    h = dt / substeps
    x = np.asarray(x, dtype=float)
    for s in range(substeps):
        ts = t + s * h
        k1 = fun(ts, x)
        k2 = fun(ts + 0.5 * h, x + (0.5 * h) * k1)
        k3 = fun(ts + 0.5 * h, x + (0.5 * h) * k2)
        k4 = fun(ts + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if project is not None:
            x = project(x)
    return x


def integrate(
    fun: RHS,
    x0: Array,
    t0: float,
    dt: float,
    nsteps: int,
    substeps: int = 1,
    project: Callable[[Array], Array] | None = None,
    callback: Callable[[int, float, Array], None] | None = None,
) -> tuple[Array, Array]:
    """Integrate ``x' = fun(t, x)`` on a fixed grid with :func:`rk4_step`.

    Parameters
    ----------
    fun
        Right-hand side on ``(n, k)`` arrays.
    x0
        Initial states ``(n, k)``.
    t0, dt, nsteps
        The output grid ``t0 + j dt`` for ``j = 0..nsteps``.
    substeps
        RK4 sub-steps per output step.
    project
        Optional map applied after each sub-step.
    callback
        Called as ``callback(j, t_j, x_j)`` after each step (progress bars).

    Returns
    -------
    times : numpy.ndarray
        Shape ``(nsteps + 1,)``.
    states : numpy.ndarray
        Shape ``(nsteps + 1, n, k)``.
    """
    x = np.asarray(x0, dtype=float)
    times = t0 + dt * np.arange(nsteps + 1)
    states = np.empty((nsteps + 1, *x.shape))
    states[0] = x
    for j in range(nsteps):
        x = rk4_step(fun, float(times[j]), x, dt, substeps, project)
        states[j + 1] = x
        if callback is not None:
            callback(j + 1, float(times[j + 1]), x)
    return times, states
