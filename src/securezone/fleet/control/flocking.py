"""Flocking of unit-speed unicycles: the paper's section 2.1.

Robot ``i`` has the potential

    V_i = Σ_{j≠i} α ‖p_i - p_j‖² + β / ‖p_i - p_j‖

(cohesion and separation), with gradient
``dV_i/dp_i = Σ_{j≠i} 2α (p_i - p_j) - β (p_i - p_j) / ‖p_i - p_j‖³``. It steers toward

    d_i = Σ_{j≠i} [ -2α (p_i - p_j) + β (p_i - p_j) / ‖p_i - p_j‖³ + (cos θ_j, sin θ_j) ],

the opposite of the gradient plus the neighbours' headings (Reynolds' alignment), with
the proportional heading control ``u_i = k · wrap(atan2(d_i) - θ_i)``, the difference
wrapped to ``(-π, π]``. (The paper's printed direction carries a minus sign on the β
term; the text says to follow the opposite of the gradient, which is what is done here.)

Nothing is guaranteed here (the paper says so): α and β are tuned and the behaviour is
tested over several seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import wrap_angle

__all__ = ["FlockingParams", "flocking_direction", "flocking_control", "circular_variance"]

Array = np.ndarray


@dataclass(frozen=True)
class FlockingParams:
    """Parameters of the flocking law (section 2.1).

    Attributes
    ----------
    alpha
        Cohesion weight α of the quadratic term.
    beta
        Separation weight β of the hyperbolic term.
    alignment
        Weight of the neighbours' heading vectors (1 in the paper).
    heading_gain
        Gain ``k`` of the proportional heading control.
    """

    alpha: float = 0.01
    beta: float = 0.3
    alignment: float = 1.0
    heading_gain: float = 1.0


_DEFAULT = FlockingParams()
_PAIRS_PER_BLOCK = 1 << 20  # pairs per block of the O(m²) separation sum


def flocking_direction(x: Array, params: FlockingParams | None = None) -> Array:
    """The direction ``d_i`` each robot steers to (section 2.1), shape ``(m, 2)``.

    Parameters
    ----------
    x
        Fleet states ``(m, k)`` with columns ``x, y, theta`` first.
    params
        :class:`FlockingParams`.

    Notes
    -----
    The cohesion and alignment sums are O(m) (``Σ_j (p_i - p_j) = m p_i - Σ_j p_j``);
    the separation term is pairwise, O(m²) time, computed in row blocks of at most
    about a million pairs so that memory stays bounded for large fleets.
    """
    p = _DEFAULT if params is None else params
    x = np.asarray(x, dtype=float)
    m = x.shape[0]
    pos = x[:, :2]
    head = np.column_stack([np.cos(x[:, 2]), np.sin(x[:, 2])])
    cohesion = -2.0 * p.alpha * (m * pos - pos.sum(axis=0))
    alignment = p.alignment * (head.sum(axis=0) - head)
    # separation: Σ_j β (p_i - p_j) / ‖p_i - p_j‖³, in row blocks of bounded memory
    separation = np.empty((m, 2))
    block = max(1, _PAIRS_PER_BLOCK // max(m, 1))
    for i0 in range(0, m, block):
        i1 = min(m, i0 + block)
        diff = pos[i0:i1, None, :] - pos[None, :, :]
        r2 = np.einsum("ijk,ijk->ij", diff, diff)
        with np.errstate(divide="ignore"):
            inv_r3 = r2**-1.5
        inv_r3[~np.isfinite(inv_r3)] = 0.0  # i = j, or coincident robots: no direction
        separation[i0:i1] = p.beta * np.einsum("ij,ijk->ik", inv_r3, diff)
    return cohesion + separation + alignment


def flocking_control(t: float, x: Array, params: FlockingParams | None = None) -> Array:
    """Heading control toward :func:`flocking_direction`: ``u_i = k wrap(∠d_i - θ_i)``.

    Parameters
    ----------
    t
        Time (unused: the law is autonomous).
    x
        Fleet states ``(m, 3)`` of :class:`securezone.fleet.dynamics.UnitUnicycle`.
    params
        :class:`FlockingParams`.

    Returns
    -------
    numpy.ndarray
        ``(m, 1)`` turn rates.
    """
    p = _DEFAULT if params is None else params
    d = flocking_direction(x, p)
    target = np.arctan2(d[:, 1], d[:, 0])
    return (p.heading_gain * wrap_angle(target - np.asarray(x)[:, 2]))[:, None]


def circular_variance(theta: Array, axis: int = -1) -> Array:
    """Circular variance ``1 - |mean(exp(iθ))|`` of headings (0: all aligned)."""
    return 1.0 - np.abs(np.mean(np.exp(1j * np.asarray(theta)), axis=axis))
