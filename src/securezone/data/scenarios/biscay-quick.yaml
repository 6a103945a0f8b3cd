# A quick look at the Bay of Biscay mission (seconds, not minutes): coarse cells and a
# long detection range. Not realistic (d = 20 km is a long range for a drone's passive
# sensor); used by the tests and by `securezone figures` (figure 6).
#
# The arithmetic: on 4 km cells a 20 km disk clears d_eff = 20 - 5.7 = 14.3 km for sure;
# a 5-cell (20 km) waist allows neighbours 20.5 km apart; the chain is at most about
# 560 km long, so 31 robots on it are 18 km apart. One more robot guards the Gironde.
name: biscay-quick
description: >-
  32 drones with a 20 km range sweep the Bay of Biscay on 4 km cells: the default
  mission's picture in a few seconds.
world: biscay
open_boundary: false
robots: 32
range_m: 20000
robot:
  # fast drones (4 m/s) so that the sweep takes 2.5 days, not 5
  speed_max_mps: 4.0
intruder_speed_mps: 1.0
dt_s: 30 min
control_dt_s: 1 min
max_substep_s: 10
duration_s: auto
hold_s: 1 h
cell_m: 4000
waist_cells: 5
smoother: true
strategy:
  name: barrier
  reference_speed: 3.4
  minor_axis: 2000
  lookahead: 20000
  end_slope: 2.0
  turn_deg: 10
  sentinels:
    - [-1.0563, 45.5937]   # the Gironde's mouth
outputs:
  animation_frames: 40
  animation_fps: 8
  map_dpi: 90
