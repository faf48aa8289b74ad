# Five minutes of search and tracking on the shipped map of configs/b2_tasc.yaml, no coordination and
# shared poses and observations, 10 seeds each: the real-maps check that no robot's cloud is wiped as
# "map cleared" while the target is on the map (false_clears), that the target is never held up by a
# searcher for long (pinned_longest_s) and that bodies do not collide. B1's own file
# (experiments/b1.yaml) is the same check on configs/b1_office.yaml.
name: tracking_b2
title: "Tracking on configs/b2_tasc.yaml: false clears, pins and contacts over 300 s"
source: "Sections 5.3 and 5.4 (the wanderer and the searchers of B1 and B2, run for 300 s)"
base: ../configs/b2_tasc.yaml
set:
  sim.duration_s: 300
  target.min_start_distance_m: 8
conditions:
  comms.mode: [none, pose]
trials: 10
seed_base: 1
stop: duration
metrics: [false_clears, pinned_longest_s, pinned_s, target_collisions, collisions, tracked_share, first_seen_s]
