"""Parsing of the comma-separated number options shared by the commands."""

from __future__ import annotations

import math

from ..errors import InputError


def parse_floats(text: str, count: int, what: str, names: str) -> tuple[float, ...]:
    """``"a,b,..."`` to ``count`` finite floats, or an :class:`InputError` naming the option.

    ``names`` is the expected form, e.g. ``"XMIN,YMIN,XMAX,YMAX"``.
    """
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise InputError(f"{what} {text!r}: expected {count} numbers {names}") from None
    if len(vals) != count or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} {text!r}: expected {count} finite numbers {names}")
    return vals


def parse_bbox(text: str, what: str = "--bbox") -> tuple[float, float, float, float]:
    """``"XMIN,YMIN,XMAX,YMAX"`` to four finite floats."""
    return parse_floats(text, 4, what, "XMIN,YMIN,XMAX,YMAX")  # type: ignore[return-value]


def parse_point(text: str, what: str = "--to") -> tuple[float, float]:
    """``"X,Y"`` to two finite floats (lon,lat for geographic runs)."""
    return parse_floats(text, 2, what, "X,Y (lon,lat for geographic runs)")  # type: ignore[return-value]
