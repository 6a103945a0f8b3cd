# The Bay of Biscay swept by a pincer of geodesic fronts (securezone/strategies/fronts.py):
# the mouth's front moving in and a front growing from the Bayonne corner, meeting halfway.
# EXPERIMENTAL, and failing today: see docs/strategies.md (the chain opens at the rias next
# to Cape Ortegal within the first hour; 1.1 % proven, measured with `spline: linear`, before
# the PCHIP default: not re-measured).
#
# The arithmetic (what the fronts' planner checks before the mission):
# - 500 m cells: d_eff = 6 - 0.71 = 5.29 km; a 6-cell (3 km) waist allows a spacing of
#   c <= 2 sqrt(5.29^2 - 1.5^2) = 10.1 km; (1.53 + 1.5) x 600 s = 1.8 km < 3 - 1 = 2 km;
# - a single front from the mouth is bounded by depth / speed (446 km at 1.53 m/s =
#   3.4 days); the pincer halves the depth (nominal meeting at 1.6 days, end of the
#   sweep 2.4 days nominal);
# - the two fronts need 95 robots at the same time at most (the mouth's 523 km and the
#   corner's quarter circle, growing to ~390 km), with the robots freed where pockets
#   vanish rejoining the nearest front (strategy.recycle); 4 sentinels close the deepest
#   inlets that the opened planning sea leaves out (strategy.opening_m); 99 of 100.
#
# Deployment at t = 0: the mouth's robots at their slots on the Ortegal-Penmarc'h line
# (dropped from ships along it); the corner front's robots on a 2.6 km circle around the
# seed, 8 km off Hendaye / San Sebastián (launched from those harbours); the sentinels at
# the inlets' entrances (launched from the nearest harbour).
name: biscay-pincer
description: >-
  100 drones (d = 6 km, 2 m/s) sweep the Bay of Biscay with two geodesic fronts, from
  the Ortegal-Penmarc'h line and from the Bayonne corner, every robot at sea.
world: biscay
open_boundary: false
robots: 100
range_m: 6000
position_error_m: 0
robot:
  speed_max_mps: 2.0
  speed_min_mps: 0.05
  turn_rate_max_radps: 0.1
  accel_max_mps2: 0.05
  gains: {kp: 0.01, kd: 0.2}
intruder_speed_mps: 1.5
dt_s: 600
control_dt_s: 30
max_substep_s: 10
duration_s: auto
hold_s: 1 h
cell_m: 500
waist_cells: 6
smoother: true
strategy:
  name: fronts
  reference_speed: 1.7
  # the corner seed (a scenario may name seeds; the code has no coordinates of the bay)
  seeds: [[-1.75, 43.5]]
  seed_speed_fraction: 1.0
  # the fronts wait at most 8 times a knot for a chain to close; beyond that a chain that
  # cannot close in time runs open (measured, docs/strategies.md)
  max_wait: 8
outputs:
  animation_frames: 80
  animation_fps: 10
  map_dpi: 110
