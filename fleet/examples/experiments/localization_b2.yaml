# Section 2.2.2's claim, "not having perfect localization will not affect the method", on the paper's
# B2 (section 5.4): four coordinated searchers (pose and observations shared) in the 70 m x 19 m
# office building, a wandering intruder from a fair random start, until a searcher first sees it or
# 400 s pass. Two conditions, paired by seed (trial i has the same target start and path in each):
#
# - truth/gps: every controller acts on its true pose (the perfect localization of the claim);
# - mcl/odom: Stage's odometry error on (per robot a fixed error of up to 1.5 % of distance and 2.5 %
#   of turn), and each controller localizing itself by Monte Carlo localization from that odometry and
#   its laser on the map (section 2.1), from a known start.
#
# truth/odom (dead reckoning, nothing to correct the odometry) is a condition of the matrix left out
# for the machine's time: this file was cut to two conditions before any of its trials ran.
#
# Table 3's measure, the time to locate the target (the team's first sighting, censored at 400 s), with
# Wilcoxon signed-rank tests paired by seed against true poses. The B1 half is
# experiments/localization.yaml.
name: localization_b2
title: "Localization: B2 (four robots) with perfect poses against each searcher's own MCL on noisy odometry"
source: "Sections 2.1, 2.2.2 and 5.4 (Table 3)"
base: ../configs/b2_tasc.yaml
set:
  sim.duration_s: 400
  target.min_start_distance_m: 8
  comms.mode: pose
conditions:
  controller.localization: [truth, mcl]
  sim.body.odom: [gps, odom]
exclude: [truth/odom, mcl/gps]
trials: 30
seed_base: 1
stop: first_observation
metrics: [first_seen_s, loc_error_median_m, loc_error_p95_m, distance_m, collisions, stalls, wall_s]
comparisons:
  - {table: table3, label: "MCL on noisy odometry against true poses", metric: first_seen_s, a: truth/gps, b: mcl/odom, test: wilcoxon, per: team}
