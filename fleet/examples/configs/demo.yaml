# The demo: the paper's A1 world (figure-8 corridors), two coordinated searchers starting at the
# bottom, a wandering intruder, lockstep, 120 s of sim time. `make run` runs it.
map:
  path: maps/a1_figure8.yaml   # relative to this file
  cell_m: 0.15                 # the paper's planning grid
sim:
  seed: 1
  dt_s: 0.1
  duration_s: 120
  mode: lockstep
robots:
  - id: r1
    start: {x_m: 8.5, y_m: 1.1, theta_deg: 180}
  - id: r2
    start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}
target:
  behaviour: wander
  speed_mps: 0.3
  start: {x_m: 10.0, y_m: 10.9, theta_deg: 0}
comms:
  mode: pose
