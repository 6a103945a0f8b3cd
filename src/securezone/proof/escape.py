"""The escape use cases: a witness to one point, and a map of where witnesses exist.

The escape problem of the paper's conclusion, on the intruder's side: a *witness*
(:mod:`.search`) proves a point possible; where the raster says "possible" but no exact
path is found, the point lies in the uncertainty band (:mod:`.classify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .classify import Classified, classify_targets, sample_targets
from .problem import EscapeProblem
from .run import PossibleSets, Run
from .search import Witness, WitnessResult, find_witnesses

__all__ = ["EscapeAnswer", "EscapeMap", "STATUS_DETAIL", "escape_map", "escape_to"]

#: what each status of a target means, in the words the command prints
STATUS_DETAIL = {
    "witness": "an undetected intruder can be there: the path is a witness",
    "secure": "reported secure: no witness (as the guarantee requires)",
    "band": "possible per the raster, but no exact path was found: the point is in the "
            "uncertainty band",
    "outside": "the point is not in the world O",
}
#: witnesses into the reported secure zone are counterexamples to the guarantee
GUARANTEE_FAILED = "A WITNESS INTO THE REPORTED SECURE ZONE: the guarantee failed here"


@dataclass(frozen=True)
class EscapeAnswer:
    """A witness search to one point (:func:`escape_to`)."""

    problem: EscapeProblem
    k: int
    witness: Witness | None
    status: str
    detail: str
    complete: bool
    witness_in_secure: bool
    check_failures: int


@dataclass(frozen=True)
class EscapeMap:
    """Witness searches to sampled targets at one sample (:func:`escape_map`)."""

    problem: EscapeProblem
    k: int
    possible: np.ndarray
    classified: Classified
    result: WitnessResult
    summary: dict


def escape_to(run: Run, target_xy: np.ndarray, k: int, *, causal: bool = False,
              range_m: float | None = None) -> EscapeAnswer:
    """Search a witness to ``target_xy`` (metric frame of the run) at sample ``k``.

    ``causal``: for smoothed runs only require the path up to ``k`` (the forward sense),
    not an undetected continuation to the end. ``range_m``: the detection range the path
    must avoid (default the run's), e.g. ``range + position_error``.
    """
    if range_m is not None and not (math.isfinite(range_m) and range_m > 0):
        raise InputError(f"--range must be a positive number of metres, got {range_m!r}")
    p = np.asarray(target_xy, float).reshape(1, 2)
    prob = EscapeProblem.from_run(run, d=range_m)
    sets = PossibleSets(run, prob.raster)
    complete = sets.smoothed and not causal
    res = find_witnesses(prob, {k: p}, complete=complete)
    w = res[k][0]
    cl = classify_targets(prob, k, p, sets.mask(k, smoothed=complete), [w])
    status = str(cl.status[0])
    bad = bool(cl.witness_in_secure[0])
    detail = GUARANTEE_FAILED if status == "witness" and bad else STATUS_DETAIL[status]
    return EscapeAnswer(problem=prob, k=k, witness=w, status=status, detail=detail,
                        complete=bool(complete), witness_in_secure=bad,
                        check_failures=int(res.check_failures))


def escape_map(run: Run, k: int, *, samples: int = 600, seed: int = 0,
               causal: bool = False) -> EscapeMap:
    """Sample ``samples`` targets in X (and a tenth as many in S) at ``k``; search witnesses."""
    if samples < 1:
        raise InputError(f"--samples must be >= 1, got {samples}")
    prob = EscapeProblem.from_run(run)
    sets = PossibleSets(run, prob.raster)
    complete = sets.smoothed and not causal
    pm = sets.mask(k, smoothed=complete)
    rng = np.random.default_rng(seed)
    n_sec = max(samples // 10, 1)
    tg = np.vstack([
        sample_targets(prob.raster, pm, samples, rng, prob.geometry),
        sample_targets(prob.raster, prob.raster.outer & ~pm, n_sec, rng, prob.geometry),
    ])
    res = find_witnesses(prob, {k: tg}, complete=complete)
    cl = classify_targets(prob, k, tg, pm, res[k])
    far = ~cl.in_band_zone & (cl.status != "secure") & (cl.status != "outside")
    has = cl.status == "witness"
    in_x = (cl.status == "witness") | (cl.status == "band")
    summary = {
        "t": float(run.times[k]), "sample_index": int(k), "samples": int(len(tg)),
        "counts": cl.counts(),
        "witness_fraction_all": float(has[in_x].mean()) if in_x.any() else 1.0,
        "witness_fraction_outside_band": float(has[far].mean()) if far.any() else 1.0,
        "witness_in_secure": int(cl.witness_in_secure.sum()),
        "check_failures": int(res.check_failures),
        "complete": bool(complete),
    }
    return EscapeMap(problem=prob, k=k, possible=pm, classified=cl, result=res, summary=summary)
