"""Set-membership observers of the paper's equation (2).

- :class:`Observer` (``bound``): the guaranteed raster observer, inner and outer
  approximations of the secure zone.
- :mod:`.baseline`: the paper's plain OpenCV recipe, for comparison only (not guaranteed).
- :mod:`.morphology`: dilation, erosion, opening and closing with disk elements.
"""

from .bound import (
    Observer,
    ObserverModel,
    ObserverSettings,
    ObserverState,
    init,
    secure_inner,
    secure_outer,
    step,
)

__all__ = [
    "Observer",
    "ObserverModel",
    "ObserverSettings",
    "ObserverState",
    "init",
    "step",
    "secure_inner",
    "secure_outer",
]
