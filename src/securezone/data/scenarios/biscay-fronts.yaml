# The Bay of Biscay swept by geodesic fronts (securezone/fleet/strategies/fronts.py): an
# alternative to the default barrier mission (`securezone run biscay`). EXPERIMENTAL: see
# docs/strategies.md for what it measures today.
#
# The arithmetic (what the fronts' planner checks before the mission):
# - on 500 m cells the observer is sure of a cell when its farthest corner is within d,
#   so a 6 km disk clears d_eff = 6 - 0.71 = 5.29 km for sure (on 1 km cells: 4.59 km);
# - between two samples a front and an intruder close in by (v + vbar) dt
#   = (1.53 + 1.5) x 600 s = 1.8 km, which must stay inside the waist minus two cells:
#   a 6-cell (3 km) waist leaves 2 km;
# - two neighbours c apart overlap on a waist 2 sqrt(d_eff^2 - c^2/4) >= 3 km, so
#   c <= 10.1 km (7.7 km on 1 km cells with a 5 km waist): the 542 km front on the mouth
#   needs 54 robots, and every inlet the front passes keeps at least one of them until
#   it is swept: the planner counts 64 robots in all (summary.json: strategy.fronts_robots_needed),
#   and refuses fewer;
# - the fronts advance at 1.53 m/s (0.9 of the 1.7 m/s reference cap), the rest left to
#   the robots sliding along their fronts.
name: biscay-fronts
description: >-
  100 drones (d = 6 km, 2 m/s) sweep the Bay of Biscay from the Ortegal-Penmarc'h line
  along geodesic fronts (level sets of the distance through the sea), every robot at sea.

world: biscay
open_boundary: false
# at most 100 robots (the brief); the planner says how many the fronts need
robots: 100
# passive acoustic detection of a quiet submarine by a small drone: a few km
range_m: 6000
position_error_m: 0

# the built-in world: the sea east of the Cape Ortegal - Penmarc'h geodesic (IHO limits),
# GSHHS high, islands as holes, 176,300 km² (see docs/world.md); the mouth is closed, as
# in the paper (a front that leaves an open mouth cannot hold what it cleared)
robot:
  # small long-endurance AUVs cruise at 1-2 m/s (2-4 knots); 2 m/s is the brief's limit
  speed_max_mps: 2.0
  # the feedback linearization of eq. (1) divides by the speed (det A = -x4): never stop
  speed_min_mps: 0.05
  turn_rate_max_radps: 0.1        # about 6 degrees per second
  accel_max_mps2: 0.05
  # eq. (1) with both poles at -0.1 1/s
  gains: {kp: 0.01, kd: 0.2}

# a diesel-electric submarine creeping on batteries to stay quiet: about 3 knots
intruder_speed_mps: 1.5

dt_s: 600              # observer samples every 10 minutes
control_dt_s: 30
max_substep_s: 10
duration_s: auto       # the plan's own length plus hold_s
hold_s: 1 h
cell_m: 500            # finer cells buy chain spacing: d_eff = d - sqrt(2) h
waist_cells: 6
smoother: true

strategy:
  name: fronts
  reference_speed: 1.7
  # the planning raster (the observer's 500 m): contours between centres of sea cells and
  # of the land cells next to them, so every reference point is within 0.71 cell of the sea
  plan_cell: 500
  # the front starts on the mouth; no point seeds: on this bay a pincer front from a
  # seed grows as a circle and needs more robots than the fleet has (the planner's
  # choices with `seeds: auto` are in summary.json)
  seeds: []
  # wait for every robot (no lag allowed): lagging robots opened the chain on this bay
  lag_cells: 0
outputs:
  animation_frames: 80
  animation_fps: 10
  map_dpi: 110
