# Two intruders in the paper's B2 building (section 6.7's extension of experiment B2, section 5.4): four
# searchers in the 70 m x 19 m office floor, two wanderers from fair random starts (out of every
# searcher's view, at least 8 m of map distance from each), each searcher keeping one particle filter
# per target. controller.allocation says which particles pull whom (controller/multi.py);
# experiments/multi_target.yaml compares the four.
map:
  path: maps/b2_tasc.yaml
sim:
  seed: 1
  duration_s: 300
robots:
  - id: r1
    start: {x_m: 21.0, y_m: 5.35, theta_deg: 180}
  - id: r2
    start: {x_m: 25.0, y_m: 5.35, theta_deg: 0}
  - id: r3
    start: {x_m: 21.0, y_m: 13.65, theta_deg: 180}
  - id: r4
    start: {x_m: 25.0, y_m: 13.65, theta_deg: 0}
targets:
  - {id: t1, fiducial_id: 1, behaviour: wander, min_start_distance_m: 8}
  - {id: t2, fiducial_id: 2, behaviour: wander, min_start_distance_m: 8}
controller:
  allocation: pooled
comms:
  mode: pose
