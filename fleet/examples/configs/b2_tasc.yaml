# The paper's experiment B2 (section 5.4): four searchers in the 70 m x 19 m office building (the
# SFU TASC floor: corridors with loops and rooms), a wandering intruder from a random start, until it
# is found or 400 s pass. Coordinated robots share pose and observations (comms.mode pose);
# uncoordinated ones share nothing (none).
map:
  path: maps/b2_tasc.yaml
sim:
  seed: 1
  duration_s: 400
robots:
  - id: r1
    start: {x_m: 21.0, y_m: 5.35, theta_deg: 180}
  - id: r2
    start: {x_m: 25.0, y_m: 5.35, theta_deg: 0}
  - id: r3
    start: {x_m: 21.0, y_m: 13.65, theta_deg: 180}
  - id: r4
    start: {x_m: 25.0, y_m: 13.65, theta_deg: 0}
target:
  behaviour: wander
comms:
  mode: pose
