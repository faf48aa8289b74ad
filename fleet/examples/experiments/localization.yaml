# Section 2.2.2's claim, "not having perfect localization will not affect the method", put to the test
# on the paper's B1 (section 5.3): two coordinated searchers (shared observation and pose) in the
# 24 m x 20.5 m office, lasers and fiducial finders narrowed to 120 degrees, a wandering intruder from a
# fair random start, five minutes of tracking. Two conditions, paired by seed (trial i has the same
# target start and path in both):
#
# - truth/gps: every controller acts on its true pose (today's default, the perfect localization the
#   claim is measured against);
# - mcl/odom: Stage's odometry error on (sim.body.odom: odom, per robot a fixed error of up to 1.5 % of
#   distance and 2.5 % of turn) and each controller localizing itself by Monte Carlo localization from
#   that odometry and its laser on the map, as the paper's robots did (section 2.1), from a known start.
#
# Tables 1 and 2 are the paper's measures: paired t-tests per robot by (seed, robot). The localization
# error (the position acted on against the truth, median and 95th percentile of a trial's ticks) says
# how good the estimate was. The B2 half of the test is experiments/localization_b2.yaml (an experiment
# file has one base config and one stop rule, and B2 stops at the first sighting).
name: localization
title: "Localization: B1 with perfect poses against each searcher's own MCL on noisy odometry"
source: "Sections 2.1, 2.2.2 and 5.3 (Tables 1 and 2)"
base: ../configs/b1_office.yaml
set:
  sim.duration_s: 300
  target.min_start_distance_m: 8
  comms.mode: pose
conditions:
  controller.localization: [truth, mcl]
  sim.body.odom: [gps, odom]
exclude: [truth/odom, mcl/gps]
trials: 30
seed_base: 1
stop: duration
metrics: [first_seen_s, unobserved_s, tracked_share, est_error_m, loc_error_median_m, loc_error_p95_m, distance_m, collisions, stalls, false_clears, wall_s]
comparisons:
  - {table: table1, label: "MCL on noisy odometry against true poses", metric: first_seen_s, a: truth/gps, b: mcl/odom, test: paired_t, per: robot}
  - {table: table2, label: "MCL on noisy odometry against true poses", metric: unobserved_s, a: truth/gps, b: mcl/odom, test: paired_t, per: robot}
figures:
  - {kind: unobserved_stacked, per: robot, conditions: [truth/gps, mcl/odom]}
