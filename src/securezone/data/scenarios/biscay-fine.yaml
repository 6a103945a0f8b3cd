# The Bay of Biscay mission on 250 m cells with the smallest fleet that closes its barrier
# (issue 13): `securezone run biscay-fine --no-occlusion`.
#
# The default mission (biscay.yaml: the same world, robots, plan and sentinels) on finer
# cells. The observer is only sure of a cell whose farthest corner is within d, so the
# cell costs sqrt(2) h of the 6 km range; at 250 m that is 0.35 km instead of 1.41 km:
# - d_eff = 6 - 0.35 = 5.65 km; a 12-cell (3 km) waist allows neighbours
#   2 sqrt(d_eff^2 - 1.5^2) = 10.9 km apart instead of 7.7 km;
# - the chain is at most 553 km: 51 barrier robots (10.8 km apart) plus the 3 sentinels,
#   54 robots, where 1 km cells need 76 (`securezone run biscay-fine --set cell_m=1000
#   --set waist_cells=5` says so and stops);
# - between two samples the front and an intruder close in by at most 1.8 km, inside the
#   3 km waist less two cells (2.5 km).
# Measured (`securezone sweep biscay --vary robots=54,58,64,76,85,100 --zip
# cell_m=1000,250 --zip waist_cells=5,12 --vary occlusion=false --target 0.95 --within 5d`,
# docs/sweep.md "Finer cells buy a smaller fleet"): with plain disks 54 robots prove
# 99.73% of the bay and 95% after 3.99 days at 250 m, as the default's 100 do at 1 km;
# at 1 km the fewest that do it are 76. The price is time: 3-4x the default's run
# (95-108 s against 29-32 s with plain disks, this 2-core machine, 2026-12-25).
# With line of sight (the default of `securezone run`) this barrier fails on the rias as
# the default's does (README).
name: biscay-fine
description: >-
  54 drones (d = 6 km, 2 m/s) sweep the Bay of Biscay on 250 m cells with the default's
  flat-ellipse barrier: the smallest fleet that closes it there (76 on 1 km cells).

# the built-in world: the sea east of the Cape Ortegal - Penmarc'h geodesic (IHO limits),
# GSHHS high, islands as holes, 176,300 km² (see docs/world.md)
world: biscay
# closed mouth, as in the paper; `open_boundary: true` lets intruders in through the mouth
# at every step (a sweep from the mouth cannot hold what it cleared against that)
open_boundary: false

# 51 form the barrier (10.8 km apart on its longest chain), 3 are sentinels
robots: 54
# passive acoustic detection of a quiet diesel-electric submarine by a small drone's
# hydrophones: a few km; 6 km is the upper end of what the brief allows
range_m: 6000
position_error_m: 0

robot:
  # small long-endurance AUVs cruise at 1-2 m/s (2-4 knots); 2 m/s is the brief's limit
  speed_max_mps: 2.0
  # the feedback linearization of eq. (1) divides by the speed (det A = -x4): never stop
  speed_min_mps: 0.05
  turn_rate_max_radps: 0.1        # about 6 degrees per second
  accel_max_mps2: 0.05
  # eq. (1) with both poles at -0.1 1/s: the references move on a scale of hours, so a
  # 10 s time constant is plenty, and it lets RK4 take 10 s steps
  gains: {kp: 0.01, kd: 0.2}

# a diesel-electric submarine creeping on batteries to stay quiet: about 3 knots (the
# brief asks for >= 1 m/s); a faster one is louder and would be heard farther than d
intruder_speed_mps: 1.5

dt_s: 600              # observer samples every 10 minutes (positions reported by acoustic modem)
control_dt_s: 30       # the strategy updates the reference points every 30 s
max_substep_s: 10      # RK4 sub-steps of the fleet dynamics
duration_s: auto       # the plan's own length (4.9 days) plus hold_s
hold_s: 1 h
cell_m: 250            # 250 m cells: 2058 x 2354 = 4.8 M cells
waist_cells: 12        # overlaps of neighbouring disks at least 3 km thick
smoother: true         # forward and backward passes (section 4.2)

strategy:
  name: barrier
  # no reference point faster than 1.7 m/s: 0.3 m/s left to the controller
  reference_speed: 1.7
  # the two sides of the flat ellipse are 2 km apart
  minor_axis: 1000
  # the ends reach the coast 12 km of advance ahead, so a ria that the front is about
  # to cut is swept, never left behind (see securezone/fleet/strategies/barrier.py)
  lookahead: 12000
  # ...and move along the front at most 2 m per metre of advance (the Landes coast needs
  # 1.6: the front meets it at 32 degrees), so they never jump
  end_slope: 2.0
  overhang: 0
  # the sweep goes into the Bayonne corner (stop_fraction: 0): stopping short would leave
  # a pocket where an intruder ahead of the front could wait, and the smoother could then
  # prove nothing ahead of the front. At the end the last front only touches the corner,
  # so much of the chain is over land; a real fleet would be recovered there
  stop_fraction: 0
  close_in: false
  # the front turns by 10 degrees (counter-clockwise) on its way to the Bayonne corner:
  # its ends meet the inner coasts at better angles (the sweep is 3 hours shorter)
  turn_deg: 10
  # sentinels: robots that sail at once to the narrow mouth of a large estuary and
  # circle there for the rest of the mission, so the barrier need not reach 30 km
  # inland to sweep it. Only estuaries walled by wide land: on 1 km cells, land
  # narrower than about 2 km lets the raster observer's X through (Arcachon's Cap
  # Ferret spit, the Gulf of Morbihan's Rhuys shore are swept instead).
  sentinels:
    - [-1.0623, 45.5812]   # Gironde, Pointe de Grave side (the mouth is 5.9 km wide)
    - [-1.0503, 45.6062]   # Gironde, Royan side
    - [-2.2075, 47.2445]   # Loire, Saint-Nazaire - Saint-Brevin (4.5 km)
