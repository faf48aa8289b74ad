# The paper's experiment B2 (section 5.4): one to four searchers in the 70 m x 19 m office building,
# coordinated (pose and observations shared) or not, a wandering intruder from a random start; a
# trial ends when a searcher first sees it, or at 400 s. 50 trials as the paper. The time to locate
# the target is the team's first sighting (censored at 400 s when never seen); Tables 3 and 4 are
# Wilcoxon signed-rank tests paired by seed.
#
# The fair start: redrawn until no searcher of the largest team could see the target at t = 0 (whichever
# way it turns) and it is at least 8 m of map distance (the fiducial finder's range) from each of them,
# judged against all four
# robots whatever the team size, so trial i has the same target start and path in every condition.
# With one robot there is no one to coordinate with (see `exclude`); Table 4 compares coordinated
# teams with the one robot.
name: b2
title: "B2: locating the target with 1 to 4 robots, with and without coordination"
source: "Section 5.4, Tables 3 and 4, Figure 15"
base: ../configs/b2_tasc.yaml
set:
  sim.duration_s: 400
  target.min_start_distance_m: 8
conditions:
  robots: [1, 2, 3, 4]
  comms.mode: [none, pose]
# One robot has no teammate to share with: 1/none and 1/pose are the same search (the same first
# sighting, path and contacts in all 30 seeds of an earlier run), so the paper's seven conditions;
# 1/pose is the one the comparisons name.
exclude: [1/none]
trials: 50
seed_base: 1
stop: first_observation
metrics: [first_seen_s, distance_m, collisions, wall_s]
comparisons:
  - {table: table3, label: "Four", metric: first_seen_s, a: 4/pose, b: 4/none, test: wilcoxon, per: team, paper: table3.4}
  - {table: table3, label: "Three", metric: first_seen_s, a: 3/pose, b: 3/none, test: wilcoxon, per: team, paper: table3.3}
  - {table: table3, label: "Two", metric: first_seen_s, a: 2/pose, b: 2/none, test: wilcoxon, per: team, paper: table3.2}
  - {table: table4, label: "4 vs. 3", metric: first_seen_s, a: 4/pose, b: 3/pose, test: wilcoxon, per: team, paper: table4.4v3}
  - {table: table4, label: "4 vs. 2", metric: first_seen_s, a: 4/pose, b: 2/pose, test: wilcoxon, per: team, paper: table4.4v2}
  - {table: table4, label: "4 vs. 1", metric: first_seen_s, a: 4/pose, b: 1/pose, test: wilcoxon, per: team, paper: table4.4v1}
  - {table: table4, label: "3 vs. 2", metric: first_seen_s, a: 3/pose, b: 2/pose, test: wilcoxon, per: team, paper: table4.3v2}
  - {table: table4, label: "3 vs. 1", metric: first_seen_s, a: 3/pose, b: 1/pose, test: wilcoxon, per: team, paper: table4.3v1}
  - {table: table4, label: "2 vs. 1", metric: first_seen_s, a: 2/pose, b: 1/pose, test: wilcoxon, per: team, paper: table4.2v1}
figures:
  - {kind: histogram, metric: first_seen_s, per: team, rows: robots, cols: comms.mode, bins: 10, paper: figure15}
