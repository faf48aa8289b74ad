# The paper's experiment B1 (section 5.3): two searchers in the 24 m x 20.5 m office, lasers and
# fiducial finders narrowed to 120 degrees, a wandering intruder from a random start, five minutes of
# tracking, in three trial types: no coordination, shared observation and pose, and shared particles
# too. 10 trials as the paper (2 robots each: 20 samples a trial type). Tables 1 and 2 are t-tests
# per robot; the pairing is by seed (trial i has the same target start and path in every trial type).
#
# The fair start: the paper places the intruder at random; here it is redrawn (deterministically from
# the seed) until no searcher could see it at t = 0, whichever way it turns, and it is at least 8 m of
# map distance from both, the fiducial finder's range: a trial then starts with a search, not with a
# sighting.
name: b1
title: "B1: tracking with and without coordination (two robots)"
source: "Section 5.3, Tables 1 and 2, Figure 13"
base: ../configs/b1_office.yaml
set:
  sim.duration_s: 300
  target.min_start_distance_m: 8
conditions:
  comms.mode: [none, pose, particles]
trials: 10
seed_base: 1
stop: duration
comparisons:
  - {table: table1, label: "Shared observation and pose", metric: first_seen_s, a: none, b: pose, test: paired_t, per: robot, paper: table1.pose}
  - {table: table1, label: "Shared observation, pose and particles", metric: first_seen_s, a: none, b: particles, test: paired_t, per: robot, paper: table1.particles}
  - {table: table2, label: "Shared observation and pose", metric: unobserved_s, a: none, b: pose, test: paired_t, per: robot, paper: table2.pose}
  - {table: table2, label: "Shared observation, pose and particles", metric: unobserved_s, a: none, b: particles, test: paired_t, per: robot, paper: table2.particles}
figures:
  - {kind: unobserved_stacked, per: robot, conditions: [none, pose, particles], paper: figure13}
