"""Interval analysis with codac: separators, pavings and guaranteed rasterization.

Modules: :mod:`.rounding` (codac on demand, the FPU rounding mode), :mod:`.footprints`
(sensor footprints as separators), :mod:`.separators` (O, the fleet, eq. 12),
:mod:`.paving` (pavings, figure 5a), :mod:`.raster` (cells proved inside or outside a
footprint). Pictures are in :mod:`securezone.viz.interval`.

The paper computes its sets with contractor and separator algebra (section 4). This
package speaks that language with `codac <https://codac.io>`_ (optional extra:
``pip install 'securezone[interval]'``); the rest of securezone imports and runs
without it, and codac is only imported when a function here needs it.

Sets and equations
------------------
- The world O, a polygon with holes (islands): :func:`sep_world`.
- The visibility set of robot ``i``, ``g_{a_i}^{-1}([0, d])``: with the distance
  ``g_a(x) = ||x - a||`` of equation (11) it is the detection disk
  (:class:`Disk`); :class:`LineOfSight` (the disk cut by land, codac's
  ``SepVisible``); :class:`Sector` (range, heading, half-angle),
  :class:`RangeField` (a range that depends on the observed position) and
  :class:`InverseFootprint` (any expression ``g`` of the robot pose) are the first
  non-disk sensors. :func:`sep_visibility`, :func:`sep_fleet`.
- The static set of equation (12), where an undetected intruder may be,
  ``X = O ∩ ⋂_i complement(g_{a_i}^{-1}([0, d]))``: :func:`sep_intruder`; the
  static secure zone is its complement in O, ``O ∩ ⋃_i g_{a_i}^{-1}([0, d])``:
  :func:`sep_secure`, paved by :func:`pave_static` (figure 5a).

Separator convention (codac 2): ``sep.separate(x)`` returns ``BoxPair(inner,
outer)`` where ``inner`` holds every point of ``x`` that may lie *outside* the set
and ``outer`` every point that may lie *inside*; so ``x \\ inner`` is proved inside
and ``x \\ outer`` proved outside.

A note on codac 2.1.2's ``SepPolygon``: for a box that touches an edge only along
one of its faces, ``SepCtcBoundary`` tests a point *on* that face, which the
polygon reports as inside, and the whole box outside the polygon is then claimed
inside (e.g. the square ``[0, 10]²`` and the box ``[10, 10.05] x [5, 5.05]``); a
paving of a square with a square hole, given to ``SepPolygon`` as one list of edges,
reports the hole as inside. :func:`sep_world`
therefore keeps codac's segment contractors (``CtcSegment``) for the boundary but
decides each remaining piece by its centre, which lies strictly inside the piece
and so strictly off the boundary, with GEOS's exact point-in-polygon predicate.

A note on rounding: importing codac 2.1.2, and many of its calls (constructing a
``SepInverse`` or an ``IntervalVector``, ``Interval.diam``, ``==``, ``pave``), switch
the whole process to rounding upward, which its interval arithmetic needs (under
round-to-nearest ``Interval(1) / Interval(3)`` is one float that misses 1/3), and
which changes every later numpy, shapely or numba result (hypothesis even refuses to
import). :func:`~.rounding.require_codac` restores round-to-nearest after the import, and every codac
computation here runs inside :class:`codac_rounding`, which restores the caller's
mode on exit. Code that calls codac itself should import it with
:func:`import_codac` and call it inside ``with codac_rounding():``.
"""

from .footprints import (
    Disk,
    Footprint,
    InverseFootprint,
    LineOfSight,
    RangeField,
    Sector,
    SeparatorFootprint,
)
from .paving import Paving, pave, pave_static
from .raster import fleet_footprints, footprint_cells
from .rounding import (
    INSTALL_HINT,
    CodacMissingError,
    codac_rounding,
    have_codac,
    import_codac,
    require_codac,
)
from .separators import sep_fleet, sep_intruder, sep_secure, sep_visibility, sep_world

__all__ = [
    "INSTALL_HINT", "CodacMissingError", "Disk", "Footprint", "InverseFootprint", "LineOfSight",
    "Paving", "RangeField", "Sector", "SeparatorFootprint", "codac_rounding", "fleet_footprints",
    "footprint_cells", "have_codac", "import_codac", "pave", "pave_static", "require_codac",
    "sep_fleet", "sep_intruder", "sep_secure", "sep_visibility", "sep_world",
]
