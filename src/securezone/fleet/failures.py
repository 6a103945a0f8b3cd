"""Fault injection in scenarios: robots that stop, go silent or drift (issue 14).

The observer of eq. (2) may only use what the fleet *reported*. A failure changes what
reaches it, never the observer itself:

- ``stop``: from ``at`` on (for ``for`` seconds, or for good) the robot holds its
  position and reports nothing;
- ``silent``: the robot keeps moving but its positions are lost during the span;
- ``drift``: its position error grows to ``error_m`` during the span. A detection disk
  of eq. (11) of a robot known to within ``error_m`` is certain only within
  ``d - error_m``: the observer raises the inner bound on that shrunk disk (nothing when
  ``error_m >= d``) and the outer approximation keeps ``d + error_m``
  (:func:`position_errors`, ``errors=`` of :func:`securezone.observer.bound.step`). The
  simulation reports the true position during a drift (only the bound grows), so the
  run record's full-range disks (``escape``, ``audit``) are the truth.

:func:`reported_mask` says, per sample and robot, whether the position reaches the
observer, the run record (``escape``, ``audit``) and ``tracks.csv``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..units import parse_duration


class Failure(BaseModel):
    """One failure entry of a scenario's ``failures:`` list.

    Attributes
    ----------
    robot
        Robot index (0-based, below ``robots``).
    at
        Start time (a duration from the mission start, e.g. ``1.5 d``).
    kind
        ``stop``, ``silent`` or ``drift``.
    for_s
        Length of the span (key ``for``); optional for ``stop`` (default: for good),
        required otherwise.
    error_m
        Position error during a ``drift`` (required there, only there).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    robot: int = Field(ge=0)
    at: float = Field(ge=0)
    kind: Literal["stop", "silent", "drift"]
    for_s: float | None = Field(None, alias="for", gt=0)
    error_m: float | None = Field(None, gt=0)

    @field_validator("at", "for_s", mode="before")
    @classmethod
    def _dur(cls, v):

        return None if v is None else parse_duration(v)

    @model_validator(mode="after")
    def _kinds(self) -> Failure:
        if self.kind != "stop" and self.for_s is None:
            raise ValueError(f"a {self.kind} failure needs 'for' (its length, e.g. '2 h')")
        if self.kind == "drift" and self.error_m is None:
            raise ValueError("a drift failure needs error_m (the position error during the span, m)")
        if self.kind != "drift" and self.error_m is not None:
            raise ValueError(f"error_m applies to drift failures only, not {self.kind}")
        return self

    @property
    def end(self) -> float:
        """End of the span (``inf`` for a stop without ``for``)."""
        return np.inf if self.for_s is None else self.at + self.for_s

    def active(self, t) -> np.ndarray:
        """Whether the failure is on at time(s) ``t`` (``at <= t < end``)."""
        t = np.asarray(t, float)
        return (t >= self.at) & (t < self.end)


def reported_mask(failures, times: np.ndarray, n: int) -> np.ndarray:
    """``(K, n)`` booleans: robot ``i``'s position at ``times[k]`` reaches the observer
    (``stop`` and ``silent`` spans drop it; a ``drift`` reports with a larger error)."""
    rep = np.ones((len(times), n), bool)
    for f in failures:
        if f.kind != "drift":
            rep[:, f.robot] &= ~f.active(times)
    return rep


def position_errors(failures, times: np.ndarray, n: int, base_m: float = 0.0) -> np.ndarray:
    """``(K, n)`` position-error bounds (m) of each report: ``base_m`` (the scenario's
    ``position_error_m``), or a drift's ``error_m`` during its span if larger."""
    err = np.full((len(times), n), float(base_m))
    for f in failures:
        if f.kind == "drift":
            on = f.active(times)
            err[on, f.robot] = np.maximum(err[on, f.robot], f.error_m)
    return err


def stopped_mask(failures, t: float, n: int) -> np.ndarray:
    """``(n,)`` booleans: robots held in place at time ``t`` (a ``stop`` is on)."""
    held = np.zeros(n, bool)
    for f in failures:
        if f.kind == "stop" and bool(f.active(t)):
            held[f.robot] = True
    return held


def area_lost(times: np.ndarray, area: np.ndarray, failures) -> float:
    """Largest drop (m²) of the proven secure area after the first failure starts:
    ``max_k (max_{k0 <= j <= k} area[j] - area[k])``."""
    if not failures:
        return 0.0
    k0 = int(np.searchsorted(times, min(f.at for f in failures)))
    if k0 >= len(area):
        return 0.0
    a = np.asarray(area[k0:], float)
    return float(np.max(np.maximum.accumulate(a) - a))


def describe(failures, duration: float) -> list[dict]:
    """What happened when, for ``summary.json``."""
    return [{"robot": f.robot, "kind": f.kind, "start_s": f.at,
             "end_s": None if f.for_s is None else min(f.end, duration),
             **({"error_m": f.error_m} if f.kind == "drift" else {})} for f in failures]
