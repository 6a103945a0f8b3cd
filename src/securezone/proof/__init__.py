"""What a run proves, checked from outside the observer (paper sections 4-5).

- :mod:`.run`: :class:`Run`, what a run folder stores (``save``/``load``), and
  :class:`PossibleSets` (stored, or recomputed by the observer);
- escape (the dual of the secure zone): :mod:`.check` (the independent checker of a
  path), :mod:`.problem` (a run's static data), :mod:`.search` and :mod:`.kernels`
  (witness paths), :mod:`.classify` (witnessed, secure, or in the band);
- :mod:`.audit`: simulated intruders against a stored run.
"""

from .run import PossibleSets, Run

__all__ = ["PossibleSets", "Run"]
