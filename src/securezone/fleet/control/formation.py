"""Formation setpoints of the paper's section 2.2: the circle and the moving ellipse.

Circle
    Robot ``i`` (``i = 0..m-1``) tracks ``c_i(t) = r (cos(a t + 2iπ/m), sin(a t + 2iπ/m))``
    with ``c_i' = a r (-sin, cos)`` and ``c_i'' = -a² c_i`` (the paper: ``r = 1``,
    ``a = 0.1``, ``m = 20``).
Moving ellipse
    ``w(t) = R(t) D(t) c(t)``; the paper takes ``R`` the rotation by ``θ = a t`` and
    ``D = diag(20 + 15 sin(a t), 20)``, and writes the derivatives by the product rule

        w'  = R D c' + R D' c + R' D c,
        w'' = R D c'' + R D'' c + R'' D c + 2 R' D c' + 2 R D' c' + 2 R' D' c,

    with ``D' = diag(15 a cos(a t), 0)``, ``D'' = diag(-15 a² sin(a t), 0)``,
    ``R' = a [[-sin θ, -cos θ], [cos θ, -sin θ]]`` and ``R'' = -a² R``.
    :func:`transform_setpoints` implements these two lines for any ``R(t)``, ``D(t)``
    (shared ``(2, 2)`` or per robot ``(m, 2, 2)``), plus an optional moving centre
    ``o(t)`` (``w = o + R D c``), which the paper's formula is with ``o = 0``.

The controllers (:func:`circle_control`, :func:`ellipse_control`) feed these setpoints
to equation (1) (:func:`securezone.fleet.control.tracking.feedback_linearization`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from .tracking import Reference, TrackingGains, feedback_linearization

__all__ = [
    "MatrixPath",
    "VectorPath",
    "circle_setpoints",
    "rotation",
    "paper_rotation",
    "paper_stretch",
    "transform_setpoints",
    "moving_ellipse_setpoints",
    "circle_control",
    "ellipse_control",
]

Array = np.ndarray
#: ``t -> (M, M', M'')``: a matrix of shape ``(2, 2)`` or ``(m, 2, 2)`` and its derivatives.
MatrixPath = Callable[[float], tuple[Array, Array, Array]]
#: ``t -> (o, o', o'')``: a point of shape ``(2,)`` or ``(m, 2)`` and its derivatives.
VectorPath = Callable[[float], tuple[Array, Array, Array]]


def circle_setpoints(t: float, m: int, a: float = 0.1, radius: float = 1.0) -> Reference:
    """Setpoints of the circle formation (section 2.2).

    ``c_i(t) = r (cos(a t + 2iπ/m), sin(a t + 2iπ/m))``, ``c_i' = a r (-sin, cos)``,
    ``c_i'' = -a² c_i``, for ``i = 0..m-1``.

    Parameters
    ----------
    t
        Time (s).
    m
        Number of robots.
    a
        Angular speed of the formation (rad/s); 0.1 in the paper.
    radius
        Circle radius; 1 in the paper.
    """
    c0, s0 = _unit_phases(m)
    ca, sa = np.cos(a * t), np.sin(a * t)
    c = ca * c0 - sa * s0  # cos(at + 2iπ/m), by the angle-addition formulas
    s = sa * c0 + ca * s0  # sin(at + 2iπ/m)
    w = np.empty((m, 2))
    dw = np.empty((m, 2))
    w[:, 0] = radius * c
    w[:, 1] = radius * s
    dw[:, 0] = -a * radius * s
    dw[:, 1] = a * radius * c
    return Reference(w, dw, (-a * a) * w)


@lru_cache(maxsize=32)
def _unit_phases(m: int) -> tuple[Array, Array]:
    """``cos(2iπ/m)`` and ``sin(2iπ/m)`` for ``i = 0..m-1`` (read-only, memoized)."""
    phi = 2.0 * np.pi * np.arange(m) / m
    c, s = np.cos(phi), np.sin(phi)
    c.flags.writeable = False
    s.flags.writeable = False
    return c, s


def rotation(theta: float, dtheta: float = 0.0, ddtheta: float = 0.0) -> tuple[Array, Array, Array]:
    """The rotation ``R(θ)`` and its time derivatives for ``θ(t)`` with ``θ'``, ``θ''``.

    ``R' = θ' J R`` and ``R'' = θ'' J R - θ'² R`` with ``J`` the rotation by π/2; for
    ``θ = a t`` these are the paper's ``R' = a [[-sin θ, -cos θ], [cos θ, -sin θ]]`` and
    ``R'' = -a² R``.
    """
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s], [s, c]])
    JR = np.array([[-s, -c], [c, -s]])
    return R, dtheta * JR, ddtheta * JR - dtheta * dtheta * R


def paper_rotation(a: float = 0.1) -> MatrixPath:
    """The paper's rotation of the ellipse's first axis, ``θ = a t`` (section 2.2)."""

    def R(t: float) -> tuple[Array, Array, Array]:
        return rotation(a * t, a, 0.0)

    return R


def paper_stretch(
    a: float = 0.1, base: float = 20.0, swing: float = 15.0, second: float = 20.0
) -> MatrixPath:
    """The paper's ``D(t) = diag(20 + 15 sin(a t), 20)`` with ``D'`` and ``D''``."""

    def D(t: float) -> tuple[Array, Array, Array]:
        s, c = np.sin(a * t), np.cos(a * t)
        return (
            np.diag([base + swing * s, second]),
            np.diag([swing * a * c, 0.0]),
            np.diag([-swing * a * a * s, 0.0]),
        )

    return D


def _mv(M: Array, v: Array) -> Array:
    """``M v`` for ``M`` of shape ``(2, 2)`` or ``(m, 2, 2)`` and ``v`` of shape ``(m, 2)``."""
    if M.ndim == 2:
        return v @ M.T
    return np.einsum("mij,mj->mi", M, v)


def _mm(A: Array, B: Array) -> Array:
    return A @ B  # broadcasts (2,2) with (m,2,2)


def transform_setpoints(
    R: tuple[Array, Array, Array],
    D: tuple[Array, Array, Array],
    c: Reference,
    center: tuple[Array, Array, Array] | None = None,
) -> Reference:
    """``w = o + R D c`` with ``w'`` and ``w''`` by the product rule (section 2.2).

    ``w'  = R D c' + R D' c + R' D c`` and
    ``w'' = R D c'' + R D'' c + R'' D c + 2 R' D c' + 2 R D' c' + 2 R' D' c``, exactly
    as the paper writes them (plus ``o'`` and ``o''`` when a centre is given).

    Parameters
    ----------
    R, D
        ``(M, M', M'')`` triples, each matrix ``(2, 2)`` or ``(m, 2, 2)``.
    c
        The base setpoints (e.g. :func:`circle_setpoints`), ``(m, 2)``.
    center
        Optional ``(o, o', o'')``, each ``(2,)`` or ``(m, 2)``.
    """
    R0, R1, R2 = (np.asarray(M, float) for M in R)
    D0, D1, D2 = (np.asarray(M, float) for M in D)
    RD = _mm(R0, D0)
    w = _mv(RD, c.w)
    dw = _mv(RD, c.dw) + _mv(_mm(R0, D1), c.w) + _mv(_mm(R1, D0), c.w)
    ddw = (
        _mv(RD, c.ddw)
        + _mv(_mm(R0, D2), c.w)
        + _mv(_mm(R2, D0), c.w)
        + 2.0 * _mv(_mm(R1, D0), c.dw)
        + 2.0 * _mv(_mm(R0, D1), c.dw)
        + 2.0 * _mv(_mm(R1, D1), c.w)
    )
    if center is not None:
        o0, o1, o2 = (np.asarray(v, float) for v in center)
        w, dw, ddw = w + o0, dw + o1, ddw + o2
    return Reference(w, dw, ddw)


def moving_ellipse_setpoints(
    t: float,
    m: int,
    a: float = 0.1,
    rotation_path: MatrixPath | None = None,
    stretch_path: MatrixPath | None = None,
    center_path: VectorPath | None = None,
) -> Reference:
    """Setpoints of the moving ellipse ``w_i(t) = R(t) D(t) c_i(t)`` (section 2.2).

    Parameters
    ----------
    t
        Time (s).
    m
        Number of robots; ``c_i`` are the unit-circle setpoints of :func:`circle_setpoints`.
    a
        Angular speed of ``c`` (and of the paper's ``R`` and ``D``).
    rotation_path, stretch_path
        ``t -> (M, M', M'')``; default the paper's :func:`paper_rotation` and
        :func:`paper_stretch` with the same ``a``.
    center_path
        Optional ``t -> (o, o', o'')`` translating the ellipse (not in the paper).
    """
    R = (rotation_path or paper_rotation(a))(t)
    D = (stretch_path or paper_stretch(a))(t)
    o = center_path(t) if center_path is not None else None
    return transform_setpoints(R, D, circle_setpoints(t, m, a), o)


def circle_control(
    t: float,
    x: Array,
    a: float = 0.1,
    radius: float = 1.0,
    gains: TrackingGains | None = None,
) -> Array:
    """Equation (1) with the circle setpoints; robot ``i`` takes setpoint ``i``.

    Parameters
    ----------
    t
        Time.
    x
        Fleet states ``(m, 4)``.
    a, radius
        See :func:`circle_setpoints`.
    gains
        Equation (1)'s gains by default.

    Returns
    -------
    numpy.ndarray
        ``(m, 2)`` inputs.
    """
    ref = circle_setpoints(t, x.shape[0], a, radius)
    return feedback_linearization(x, ref.w, ref.dw, ref.ddw, gains)


def ellipse_control(
    t: float,
    x: Array,
    a: float = 0.1,
    rotation_path: MatrixPath | None = None,
    stretch_path: MatrixPath | None = None,
    center_path: VectorPath | None = None,
    gains: TrackingGains | None = None,
) -> Array:
    """Equation (1) with the moving-ellipse setpoints of :func:`moving_ellipse_setpoints`."""
    ref = moving_ellipse_setpoints(t, x.shape[0], a, rotation_path, stretch_path, center_path)
    return feedback_linearization(x, ref.w, ref.dw, ref.ddw, gains)
