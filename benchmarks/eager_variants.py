"""The observer's eager pass before issue 13's ring search, for side-by-side timings.

``with cell_search(): ...`` runs :mod:`securezone.observer.bound` with the cell-by-cell
search of :func:`securezone.observer.kernels.retighten_near` (every offset or block in
order of gap from 0) instead of :func:`securezone.observer.eager.retighten_near`; both
write the same bounds (``tests/observer/test_eager.py``), so only the time differs.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from securezone.observer import bound as B
from securezone.observer import kernels as K


def _cell_search_pass(model, state, px, py, touched) -> None:
    """``bound._retighten_near`` as it was, calling the cell-by-cell kernel."""
    state.tile_gap = None
    if not len(px):
        return
    g = model.grid
    tg = B._tile_gap(model, state.tile_inner_min, state.inner_reach)
    state.tile_gap = tg
    reach = model.settings.inner_range + 2 * g.h
    sval = 2 * (state.k % 32767) + 2
    K.retighten_near(
        state.inner_field, state.inner_reach, px, py, reach, g.x0, g.y0, g.h, tg,
        model.search_tables(state.block_min), 8 * g.h, touched, state.stamp, np.uint16(sval),
        model.coast,
    )


@contextmanager
def cell_search():
    """Run the observer with the cell-by-cell eager search inside the block."""
    saved = B._retighten_near
    B._retighten_near = _cell_search_pass
    try:
        yield
    finally:
        B._retighten_near = saved
