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
from dataclasses import fields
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
    params = dict(params or {})
    loop = params.pop("closed_loop", None)
    if loop is not None and loop is not False:  # a wrapper around the plan (closed_loop.py)
        from .closed_loop import ClosedLoop, ClosedLoopParams

        if loop is True:
            loop = {}
        if not isinstance(loop, Mapping):
            raise StrategyParamError("closed_loop must be true, false or a mapping of its settings "
                                     "(lost_after, leak_cells, margin_m, duration_factor, shifts)",
                                     "closed_loop")
        known_loop = {f.name for f in fields(ClosedLoopParams)}
        bad = sorted(set(loop) - known_loop)
        if bad:
            raise StrategyParamError(f"unknown closed_loop setting {bad[0]!r} (known: "
                                     f"{', '.join(sorted(known_loop))})", "closed_loop")
        try:
            lp = ClosedLoopParams(**loop)
        except (InputError, TypeError) as e:
            raise StrategyParamError(str(e), "closed_loop") from None
        inner = make_strategy(name, params)
        from .closed_loop import FORMATIONS

        if not any(isinstance(inner, c) for c in FORMATIONS):
            raise StrategyParamError(f"closed_loop works with the {', '.join(c.name for c in FORMATIONS)} "
                                     f"strategy, not {name!r}", "closed_loop")
        return ClosedLoop(inner, lp)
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
