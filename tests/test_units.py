"""Units shared by every room: durations, the level-time names, one format for areas."""

from __future__ import annotations

import numpy as np
import pytest

from securezone.units import first_time, format_area, parse_duration, target_column


def test_format_area():
    assert format_area(176_307e6) == "176,307 km²"
    assert format_area(12.345e6) == "12.35 km²"
    assert format_area(0.0) == "0 km²"
    assert format_area(7041.6) == "7042 m²"


def test_durations_and_levels():
    assert parse_duration("10 min") == 600.0 and parse_duration("1.5 d") == 129600.0
    with pytest.raises(ValueError):
        parse_duration("10 parsecs")
    assert target_column(0.95) == "time_to_95_percent_s"
    t = np.array([0.0, 10.0, 20.0])
    assert first_time(t, [0.5, 0.95, 1.0], 0.95) == 10.0
    assert first_time(t, [0.5, 0.9, 0.94], 0.95) is None
