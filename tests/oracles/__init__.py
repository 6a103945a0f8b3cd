"""Independent judges shared by the tests: nothing here imports the code it judges.

- :mod:`.observer`: the continuous problem of eq. (2) in exact vector geometry (shapely);
  imports nothing from securezone (checked by a test);
- :mod:`.line_of_sight`: the visible part of each detection disk, land removed exactly;
- :mod:`.scenarios`: fleets and worlds of the oracle suite (barriers, coasts, shuttles);
- :mod:`.harness`: runs the raster observer and the oracle side by side;
- :mod:`.escape_cases`: small stored runs for the proof tools (escape, audit).
"""
