"""Fleet strategies: (time, fleet state, secure zone) -> reference points.

* :mod:`.base`: the :class:`Strategy` interface and :class:`SecureZoneView`;
* :mod:`.barrier`: the flat-ellipse barrier sweep of the paper's section 4.3 (figure 6);
* :mod:`.fronts`: geodesic fronts, chains on the level sets of a distance through the sea
  (any sea, islands included).

:func:`make_strategy` builds one from its registry name and a parameter mapping (what a
scenario file's ``strategy:`` section holds); a strategy class with a ``from_params``
class method parses its own parameters (the barrier's start line and sentinels), the
others go through :func:`~.base.parse_params`. The registry knows no parameter names.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...errors import InputError
from .barrier import BarrierParams, BarrierPlan, BarrierStrategy, ellipse_perimeter_points
from .base import MissionContext, SecureZoneView, Strategy, StrategyParamError, parse_params
from .fronts import FrontsParams, FrontsStrategy

__all__ = [
    "STRATEGIES",
    "BarrierParams",
    "BarrierPlan",
    "BarrierStrategy",
    "FrontsParams",
    "FrontsStrategy",
    "MissionContext",
    "SecureZoneView",
    "Strategy",
    "ellipse_perimeter_points",
    "StrategyParamError",
    "make_strategy",
]

#: Strategy classes by name, with the dataclass of their parameters.
STRATEGIES: dict[str, tuple[type[Strategy], type]] = {
    "barrier": (BarrierStrategy, BarrierParams),
    "fronts": (FrontsStrategy, FrontsParams),
}


def make_strategy(name: str, params: Mapping[str, Any] | None = None) -> Strategy:
    """The strategy ``name`` with parameters ``params`` (unknown keys are refused).

    Raises
    ------
    StrategyParamError
        For an unknown name or parameter (naming the valid ones) or a value out of range;
        its ``key`` names the parameter.
    """
    try:
        cls, ptype = STRATEGIES[name]
    except KeyError:
        raise StrategyParamError(f"unknown strategy {name!r}: choose one of {', '.join(STRATEGIES)}",
                                 None) from None
    params = dict(params or {})
    try:
        return cls.from_params(params) if hasattr(cls, "from_params") else cls(
            parse_params(ptype, params, name))
    except StrategyParamError:
        raise
    except InputError as e:
        key = next((k for k in params if f" {k} " in f" {e} "), None)
        raise StrategyParamError(str(e), key) from None
