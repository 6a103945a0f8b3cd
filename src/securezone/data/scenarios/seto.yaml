# The Seto Inland Sea (Japan): an archipelago of 156 islands (GSHHS intermediate, see
# tools/derive_seto.py), closed at its openings to the ocean (Kanmon, Hoyo, Naruto,
# Kitan; Osaka Bay inside, behind the Akashi strait), swept by geodesic fronts from
# seeds the planner picks (securezone/fleet/strategies/fronts.py).
#
# The fleet size is the planner's (`securezone plan seto`):
# - on 500 m cells a 6 km disk is sure of d_eff = 6 - 0.71 = 5.29 km; a 6-cell (3 km)
#   waist allows neighbours c <= 2 sqrt(d_eff^2 - (1.5 km)^2) = 10.1 km apart, and
#   (v + vbar) dt = (1.53 + 1.5) x 600 s = 1.8 km < 3 - 2 x 0.5 km;
# - a closed sea has no mouth: fronts grow from seeds, chosen greedily at the open-water
#   point farthest through the sea from the others; with 3 seeds the fronts (up to 19
#   at once, split by the islands) need 69 robots: their longest chains over c, plus one
#   for each inlet a front leaves behind while it sweeps it. Fewer robots make the
#   planner pick fewer seeds (a slower sweep); fewer than 38 are refused.
name: seto
description: >-
  69 drones (d = 6 km, 2 m/s) sweep the Seto Inland Sea, 156 islands, from three seeds
  along geodesic fronts that split around the islands and rejoin behind them.
world: seto
open_boundary: false
robots: 69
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
  seeds: auto
  max_seeds: 3
outputs:
  animation_frames: 80
  animation_fps: 10
  map_dpi: 110
