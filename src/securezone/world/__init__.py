"""The world O: the sea polygon (islands as holes), its metric frame and its raster.

- :mod:`.sea`: :class:`World` (the sea in a metric frame, the lon/lat transform with
  densified edges, export back to lon/lat on the safe side) and the built-in seas;
- :mod:`.grid`: :class:`Grid` (origin, cell side, shape) and the exact safe-side rasters
  of O (inner, outer, coastal cells);
- :mod:`.coastlines`: GSHHS shorelines cut to a bounding box (``securezone world``).
"""

from .grid import CoastCells, Grid, WorldRaster, rasterize
from .sea import Frame, World, builtin_world, load_world

__all__ = ["CoastCells", "Frame", "Grid", "World", "WorldRaster", "builtin_world", "load_world",
           "rasterize"]
