"""Sample times: the one lookup of a requested time among a run's sample times.

The observer's sets exist only at the sample times (eq. 2 is stepped there), and an
intruder moves ``vbar |t - T|`` between two times, so a zone is never written under
a time it does not hold: a requested time must be a sample time, up to the rounding
of the same decimal number (two units in the last place), or it is refused with the
nearest sample times named.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


def sample_index(times: np.ndarray, t: float | str | None, source: str | None = None) -> int:
    """Index of the sample time ``t`` in ``times`` (the last sample when ``t`` is None).

    Parameters
    ----------
    times
        Strictly increasing sample times (s).
    t
        The requested time (a number or its text, as typed after ``--at``).
    source
        The file the times came from, for the error message.

    Raises
    ------
    InputError
        If ``t`` is not a number or not one of the sample times; the message names the
        nearest sample times before and after ``t``.
    """
    times = np.asarray(times, dtype=float)
    if t is None:
        return len(times) - 1
    try:
        tv = float(t)
    except (TypeError, ValueError):
        raise InputError(f"--at {t!r} is not a number of seconds", source) from None
    if not math.isfinite(tv):
        raise InputError(f"--at {t!r} is not a finite time", source)
    tol = 2.0 * float(np.spacing(abs(tv))) if tv != 0 else 0.0
    hit = np.flatnonzero(np.abs(times - tv) <= tol)
    if len(hit):
        return int(hit[0])
    k = int(np.searchsorted(times, tv))
    near = [f"{times[j]:.17g}" for j in (k - 1, k) if 0 <= j < len(times)]
    raise InputError(
        f"--at {t}: not a sample time (the sets exist only at sample times); the nearest are "
        f"{' and '.join(near)} s: give one of them exactly",
        source,
    )
