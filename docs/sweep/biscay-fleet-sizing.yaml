# Fleet sizing study for the Bay of Biscay (docs/sweep.md): how many drones, with what
# detection range, prove 95% of the bay free of intruders within 2 days?
#
#   securezone sweep docs/sweep/biscay-fleet-sizing.yaml --out biscay-sweep
#
# The default mission (securezone/data/scenarios/biscay.yaml) with faster drones: at
# 2 m/s its front needs 440 km / 1.7 m/s = 3 days to cross the bay whatever the fleet,
# so no fleet could answer "within 2 days"; at 4 m/s (surface drones, 8 knots) the
# front may advance at 3.4 m/s (the chain's 5-cell waist allows (5 km - 2 km) / 600 s -
# 1.5 m/s = 3.5 m/s). The missions stop at the deadline (2 days), and the smoother is
# off: the planner's question is about the causal zone, known while the mission runs.
name: biscay-fleet-sizing
description: >-
  Drones at 4 m/s sweep the Bay of Biscay with the default barrier; robots 40-120 x
  range 4-8 km on 1 km cells, 2 days each.
world: biscay
open_boundary: false
robots: 100
range_m: 6000
robot:
  speed_max_mps: 4.0
  speed_min_mps: 0.05
  turn_rate_max_radps: 0.1
  accel_max_mps2: 0.05
  gains: {kp: 0.01, kd: 0.2}
intruder_speed_mps: 1.5
dt_s: 600
control_dt_s: 30
max_substep_s: 10
duration_s: 2 d
cell_m: 1000            # the default's 1 km cells (the coarse end: 250 m takes 20x longer)
waist_cells: 5
smoother: false
# the paper's plain detection disks: with line-of-sight footprints (the default since
# issue 17) the barrier's ends over the Galician rias let intruders round them and no
# fleet of this study proves more than 30% (measured: 28-29% at 7-8 km, 80-120 robots)
occlusion: false
strategy:
  name: barrier
  reference_speed: 3.4
  minor_axis: 1000
  lookahead: 12000
  end_slope: 2.0
  overhang: 0
  stop_fraction: 0
  close_in: false
  turn_deg: 10
  sentinels:
    - [-1.0623, 45.5812]   # Gironde, Pointe de Grave side
    - [-1.0503, 45.6062]   # Gironde, Royan side
    - [-2.2075, 47.2445]   # Loire, Saint-Nazaire - Saint-Brevin

sweep:
  product:
    robots: 40:120:10            # the first axis: the one the answer minimizes
    range_m: 4000:8000:1000      # one line per range in sweep.png
  target: 0.95
  within: 2 d
