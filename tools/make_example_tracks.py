"""Write examples/patrol.csv: six robots sweeping a 20 km x 8 km strait as a barrier.

Run from the repository root: ``python tools/make_example_tracks.py``.
"""

from __future__ import annotations

import numpy as np

from securezone.io import write_tracks

n = 6
width, height = 20_000.0, 8_000.0
speed = 2.0  # m/s
dt = 60.0  # s between samples
d = 900.0  # spacing 8 km / 6 robots ~ 1.33 km < 2 d
ys = (np.arange(n) + 0.5) * height / n
times = np.arange(0, width / speed + dt, dt)
rows_t, rows_r, rows_x, rows_y = [], [], [], []
for t in times:
    x = min(200.0 + speed * t, width - 200.0)
    for i, y in enumerate(ys):
        wobble = 150.0 * np.sin(2 * np.pi * t / 1200.0 + i)
        rows_t.append(t)
        rows_r.append(f"auv{i + 1}")
        rows_x.append(x + wobble)
        rows_y.append(y)
write_tracks("examples/patrol.csv", rows_t, rows_r, rows_x, rows_y, geographic=False)
print(f"examples/patrol.csv: {len(times)} samples, {n} robots")
