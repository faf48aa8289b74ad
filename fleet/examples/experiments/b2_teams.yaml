# The paper's B2 (section 5.4) for the teams its Table 3 finds coordination pays for, three and four
# searchers, coordinated (pose and observations shared) or not, at the paper's 50 trials; everything
# else as experiments/b2.yaml (the building, the fair start judged against all four robots, a trial
# ends at the first sighting or at 400 s). Seeds 1 to 50: the first 30 are b2.yaml's at 30 trials.
# Table 3 (rows Four and Three) and Table 4's 4 vs. 3 are Wilcoxon signed-rank tests paired by seed.
name: b2_teams
title: "B2, three and four robots, with and without coordination, 50 trials"
source: "Section 5.4, Tables 3 and 4 (rows Four and Three; 4 vs. 3)"
base: ../configs/b2_tasc.yaml
set:
  sim.duration_s: 400
  target.min_start_distance_m: 8
conditions:
  robots: [3, 4]
  comms.mode: [none, pose]
trials: 50
seed_base: 1
stop: first_observation
metrics: [first_seen_s, distance_m, collisions, wall_s, dispersion_m, overlap_share, same_chase_share]
comparisons:
  - {table: table3, label: "Four", metric: first_seen_s, a: 4/pose, b: 4/none, test: wilcoxon, per: team, paper: table3.4}
  - {table: table3, label: "Three", metric: first_seen_s, a: 3/pose, b: 3/none, test: wilcoxon, per: team, paper: table3.3}
  - {table: table4, label: "4 vs. 3", metric: first_seen_s, a: 4/pose, b: 3/pose, test: wilcoxon, per: team, paper: table4.4v3}
figures:
  - {kind: histogram, metric: first_seen_s, per: team, rows: robots, cols: comms.mode, bins: 10, paper: figure15}
