# Two intruders (paper section 6.7): each searcher keeps one particle filter per target, told apart by
# their fiducial ids; controller.allocation says which particles pull whom (none, pooled, assigned,
# optimal: controller/multi.py). Three searchers in the paper's B1 office, two wanderers from random
# starts out of every searcher's view, two minutes.
map:
  path: maps/b1_office.yaml
sim:
  seed: 1
  duration_s: 120
robots:
  - id: r1
    start: {x_m: 11.0, y_m: 5.75, theta_deg: 180}
  - id: r2
    start: {x_m: 13.0, y_m: 5.75, theta_deg: 0}
  - id: r3
    start: {x_m: 15.0, y_m: 5.75, theta_deg: 0}
targets:
  - {id: t1, fiducial_id: 1, behaviour: wander, min_start_distance_m: 8}
  - {id: t2, fiducial_id: 2, behaviour: wander, min_start_distance_m: 8}
controller:
  allocation: assigned
comms:
  mode: pose
