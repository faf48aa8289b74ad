# The paper's experiment B1 (section 5.3): two searchers in the 24 m x 20.5 m office, lasers narrowed
# to 120 degrees, a wandering intruder from a random start, five minutes of tracking. Switch
# comms.mode between none, pose and particles for the paper's three trial types.
map:
  path: maps/b1_office.yaml
sim:
  seed: 1
  duration_s: 300
robots:
  - id: r1
    start: {x_m: 11.0, y_m: 5.75, theta_deg: 180}
  - id: r2
    start: {x_m: 13.0, y_m: 5.75, theta_deg: 0}
sensors:
  laser: {fov_deg: 120}
  fiducial: {fov_deg: 120}
target:
  behaviour: wander
comms:
  mode: pose
