# The Bay of Biscay barrier mission (paper section 4, figure 6): the baseline (`securezone run biscay-barrier`).
# (The default of `securezone run` is the geodesic-fronts pincer, biscay.yaml; see docs/strategies.md.)
#
# A fleet of 100 small underwater drones enters the bay on the Cape Ortegal - Penmarc'h
# line and sweeps it with a barrier (a flat ellipse of reference points, section 4.3)
# toward the inner corner at Bayonne. The guaranteed observer (eq. 2) and the smoother
# (section 4.2) prove which part of the bay no submarine can be in.
#
# The arithmetic (what `securezone.mission.barrier_arithmetic` checks at run time):
# - on 1 km cells the observer is only sure of a cell when its farthest corner is within
#   d, so a 6 km disk clears d_eff = 6 - 1.41 = 4.59 km for sure;
# - two neighbours c apart overlap on a waist 2 sqrt(d_eff^2 - c^2/4); asking for a 5-cell
#   (5 km) waist allows c <= 7.7 km;
# - the mouth is 523 km; with the ends reaching into rias the chain is at most 553 km:
#   97 robots on it are 5.7 km apart (waist 7.2 km). A single row of 100 robots 12 km
#   apart (2 d) would not close even in the continuum (the disks would only touch), and
#   a flat ellipse has two sides: its points are spread by arc length with a
#   quarter-spacing phase, so the two sides interleave and act as one row with half the
#   spacing (2 x 553 km / 97 along the perimeter, 5.7 km along the chain);
# - between two samples the front and an intruder close in by (ds/dt + vbar) dt
#   = (1.54 + 1.5) x 600 s = 1.8 km, well inside the waist;
# - the bay is 440 km deep from the mouth to Bayonne; the front goes as fast as the robots
#   allow (no reference point faster than 1.7 m/s): up to 1.54 m/s in the open bay,
#   0.73 m/s along the Landes, where the front meets the coast at a grazing angle and its
#   end slides along it at twice the front's speed. The sweep takes 4.9 days, inside the
#   7-day limit; in a closed bay the front need not outrun the intruder (it only has to
#   stay closed), so the result does not depend on vbar (the same 99.7% at 1 m/s).
name: biscay-barrier
description: >-
  100 drones (d = 6 km, 2 m/s) sweep the Bay of Biscay from the Ortegal-Penmarc'h line to
  Bayonne with a flat-ellipse barrier; 3 of them guard the Gironde and Loire estuaries.

# the built-in world: the sea east of the Cape Ortegal - Penmarc'h geodesic (IHO limits),
# GSHHS high, islands as holes, 176,300 km² (see docs/world.md)
world: biscay
# closed mouth, as in the paper; `open_boundary: true` lets intruders in through the mouth
# at every step (a sweep from the mouth cannot hold what it cleared against that)
open_boundary: false

# at most 100 robots (the brief); 97 form the barrier, 3 are sentinels (strategy below)
robots: 100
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
cell_m: 1000           # 1 km cells: 518 x 592 = 0.31 M cells, ~16 ms an observer step
waist_cells: 5         # overlaps of neighbouring disks at least 5 cells thick
smoother: true         # forward and backward passes (section 4.2)

strategy:
  name: barrier
  # no reference point faster than 1.7 m/s: 0.3 m/s left to the controller
  reference_speed: 1.7
  # the two sides of the flat ellipse are 2 km apart
  minor_axis: 1000
  # the ends reach the coast 12 km of advance ahead, so a ria that the front is about
  # to cut is swept, never left behind (see securezone/strategies/barrier.py)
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
