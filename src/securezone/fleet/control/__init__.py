"""Controllers of the paper's section 2, pure functions of the fleet state and time.

* :mod:`.tracking`: the feedback-linearizing law of equation (1) and :class:`Reference`;
* :mod:`.formation`: circle and moving-ellipse setpoints (section 2.2);
* :mod:`.flocking`: the potential-field flocking law (section 2.1);
* :mod:`.convoy`: leader, virtual odometer and followers (section 2.3);
* :mod:`.prescribed`: trajectories decided a priori (functions or splines).
"""

from __future__ import annotations

from .convoy import (
    ConvoyHistory,
    ConvoyParams,
    convoy_control,
    convoy_history_init,
    convoy_history_update,
    convoy_targets,
    leader_reference,
)
from .flocking import FlockingParams, circular_variance, flocking_control, flocking_direction
from .formation import (
    circle_control,
    circle_setpoints,
    ellipse_control,
    moving_ellipse_setpoints,
    paper_rotation,
    paper_stretch,
    rotation,
    transform_setpoints,
)
from .prescribed import FunctionTrajectory, SplineTrajectory, prescribed_control
from .tracking import Reference, ReferenceFn, TrackingGains, feedback_linearization, track

__all__ = [
    "ConvoyHistory",
    "ConvoyParams",
    "convoy_control",
    "convoy_history_init",
    "convoy_history_update",
    "convoy_targets",
    "leader_reference",
    "FlockingParams",
    "circular_variance",
    "flocking_control",
    "flocking_direction",
    "circle_control",
    "circle_setpoints",
    "ellipse_control",
    "moving_ellipse_setpoints",
    "paper_rotation",
    "paper_stretch",
    "rotation",
    "transform_setpoints",
    "FunctionTrajectory",
    "SplineTrajectory",
    "prescribed_control",
    "Reference",
    "ReferenceFn",
    "TrackingGains",
    "feedback_linearization",
    "track",
]
