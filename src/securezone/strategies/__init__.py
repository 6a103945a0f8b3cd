"""Fleet strategies: (time, fleet state, secure zone) -> reference points.

* :mod:`.base`: the :class:`Strategy` interface and :class:`SecureZoneView`;
* :mod:`.barrier`: the flat-ellipse barrier sweep of the paper's section 4.3 (figure 6).

:func:`make_strategy` builds one from its registry name and a parameter mapping (what a
scenario file's ``strategy:`` section holds).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from ..errors import InputError
from .barrier import BarrierParams, BarrierPlan, BarrierStrategy, ellipse_perimeter_points
from .base import SecureZoneView, Strategy

__all__ = [
    "STRATEGIES",
    "BarrierParams",
    "BarrierPlan",
    "BarrierStrategy",
    "SecureZoneView",
    "Strategy",
    "ellipse_perimeter_points",
    "make_strategy",
]

#: Strategy classes by name, with the dataclass of their parameters.
STRATEGIES: dict[str, tuple[type[Strategy], type]] = {
    "barrier": (BarrierStrategy, BarrierParams),
}


def make_strategy(name: str, params: Mapping[str, Any] | None = None) -> Strategy:
    """The strategy ``name`` with parameters ``params`` (unknown keys are refused).

    Raises
    ------
    InputError
        For an unknown name or parameter, naming the valid ones.
    """
    try:
        cls, ptype = STRATEGIES[name]
    except KeyError:
        raise InputError(f"unknown strategy {name!r}: choose one of {', '.join(STRATEGIES)}") from None
    params = dict(params or {})
    known = {f.name for f in fields(ptype)}
    bad = sorted(set(params) - known)
    if bad:
        raise InputError(
            f"unknown parameter(s) {', '.join(bad)} for strategy {name!r}; "
            f"known: {', '.join(sorted(known))}"
        )
    if params.get("start") is not None:
        params["start"] = tuple(tuple(float(v) for v in pt) for pt in params["start"])
    return cls(ptype(**params))
