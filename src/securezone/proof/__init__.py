"""What a run proves, checked from outside the observer (paper sections 4-5).

- :mod:`.run`: :class:`~securezone.proof.run.RunRecord`, what a run folder stores;
- :mod:`.escape`: witness paths (the dual of the secure zone) and their checker;
- :mod:`.audit`: simulated intruders against a stored run.
"""
