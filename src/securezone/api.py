"""The Python API in three lines: load tracks, run the observer, save a GeoPackage.

>>> from securezone.api import read_logs, observe            # doctest: +SKIP
>>> run = observe(read_logs(["alpha.gpx", "bravo.nmea"]), range_m=600, intruder_speed=0.5,
...               bbox=(-4.60, 48.30, -4.50, 48.36))          # doctest: +SKIP
>>> run.save_gpkg("secure_zone.gpkg")                        # doctest: +SKIP

``observe`` is the computation of ``securezone observe`` (eq. 2 over the merged fixes,
:mod:`securezone.io.samples`); the ``save_*`` methods write the same files.
"""

from __future__ import annotations

from .io import Tracks
from .io.logs import ReadOptions, read_logs
from .mission.observe import Observation
from .mission.observe import observe as _observe

__all__ = ["Observation", "ReadOptions", "observe", "read_logs"]


def observe(tracks: Tracks, *, range_m: float, intruder_speed: float, world: str | None = None,
            bbox: tuple[float, float, float, float] | None = None, cell: float | None = None,
            position_error: float = 0.0, sample_period: float | None = None,
            occlusion: bool = True) -> Observation:
    """Run the guaranteed observer (eq. 2) on ``tracks``: :func:`securezone.mission.observe.observe`.

    ``world`` is a GeoJSON path or a built-in name, ``bbox`` a box in the tracks'
    coordinates; the result's ``save_gpkg``/``save_geotiff`` write the files of
    ``securezone observe``, ``run()`` the run record ``escape`` and ``audit`` read.
    """
    return _observe(tracks, range_m=range_m, intruder_speed=intruder_speed, world=world,
                    bbox=bbox, cell=cell, position_error=position_error,
                    sample_period=sample_period, occlusion=occlusion, progress=False)
