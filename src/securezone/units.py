"""Units and the names of derived quantities, shared by every room.

Durations in scenario files and on the command line (``"10 min"``, ``"5.5 d"``), and the
summary key of the time to reach a secured fraction (``time_to_95_percent_s``).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

__all__ = ["first_time", "format_area", "parse_duration", "target_column"]

_UNITS = {"s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0, "hr": 3600.0, "d": 86400.0, "day": 86400.0,
          "days": 86400.0}


def parse_duration(value: Any) -> float:
    """Seconds from a number or a string such as ``"600 s"``, ``"10 min"``, ``"5.5 d"``."""
    if isinstance(value, bool):
        raise ValueError("expected a duration (a number of seconds, or e.g. '10 min', '5 d')")
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([a-z]*)\s*", value)
        if m:
            try:
                num = float(m.group(1))
            except ValueError:
                num = None
            unit = m.group(2) or "s"
            if num is not None and unit in _UNITS:
                return num * _UNITS[unit]
    raise ValueError(f"{value!r} is not a duration: give seconds, or a number with s, min, h or d")


def target_column(target: float) -> str:
    """``time_to_95_percent_s`` for 0.95: the name summary.json uses for such a time."""
    pct = 100.0 * target
    return f"time_to_{pct:.0f}_percent_s" if abs(pct - round(pct)) < 1e-9 else f"time_to_{pct:g}_percent_s"


def first_time(times, fraction, level: float, tol: float = 0.0) -> float | None:
    """The first time at which ``fraction`` reaches ``level`` (within ``tol``), or None."""
    k = np.flatnonzero(np.asarray(fraction) >= level - tol)
    return float(times[k[0]]) if len(k) else None


def format_area(m2: float) -> str:
    """One format for areas in every message: km² with thousands separators, 4 significant
    digits below 1,000 km², m² below 0.01 km²."""
    km2 = m2 / 1e6
    if abs(km2) >= 1000:
        return f"{km2:,.0f} km²"
    if abs(km2) >= 0.01 or km2 == 0:
        return f"{km2:.4g} km²"
    return f"{m2:.4g} m²"
