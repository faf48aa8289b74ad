# Two intruders in the B2 building (paper section 6.7: "a separate particle filter for each target"; the
# paper names two allocations and asks for others): four coordinated searchers (pose and observations
# shared), two wanderers from fair random starts (out of every searcher's view, at least 8 m of map
# distance from each, the second also from the first), each searcher keeping one filter per target.
# The conditions are the four allocations of controller/multi.py:
#   none      every filter pooled, eq. 5 alone (footprints and observations shared, the work not divided)
#   pooled    every filter pooled, divided by eqs. 6-8 (the paper's "divided purely spatially")
#   assigned  each target its searcher of least total map distance to its cloud, the rest pooled (the paper's)
#   optimal   every searcher assigned by a min-cost assignment over the whole distance matrix, a spread
#             cloud taking more searchers (this project's)
# A trial ends once both targets have been seen (sim.stop_when all_seen), or at 240 s. Trial i has seed
# seed_base + i in every condition: the same target starts and wander goals, so the tests pair by seed.
# The measures: all_seen_s, the time until every target has been seen (a trial in which one never was
# enters at the 240 s limit), and tracked_share_all, over both targets the share of the ticks after a
# target's first sighting in which someone sees it (here: while the team searches for the other one).
name: multi_target
title: "Two intruders in B2: four ways to allocate the searchers to the targets' particle filters"
source: "Section 6.7 (the extension), on experiment B2's building and team (section 5.4)"
base: ../configs/b2_two_targets.yaml
set:
  sim.duration_s: 240
conditions:
  controller.allocation: [none, pooled, assigned, optimal]
trials: 30
seed_base: 1
stop: all_seen
metrics: [all_seen_s, tracked_share_all, targets_seen, first_seen_s, distance_m, overlap_share, collisions, wall_s]
tables:
  all_seen: {title: "Time until both targets have been seen (Wilcoxon signed-rank, paired by seed)"}
  tracked: {title: "Share of the time a seen target stays in view (Wilcoxon signed-rank, paired by seed)"}
comparisons:
  - {table: all_seen, label: "pooled vs none", metric: all_seen_s, a: pooled, b: none, test: wilcoxon, per: team}
  - {table: all_seen, label: "assigned vs pooled", metric: all_seen_s, a: assigned, b: pooled, test: wilcoxon, per: team}
  - {table: all_seen, label: "optimal vs pooled", metric: all_seen_s, a: optimal, b: pooled, test: wilcoxon, per: team}
  - {table: all_seen, label: "optimal vs assigned", metric: all_seen_s, a: optimal, b: assigned, test: wilcoxon, per: team}
  - {table: tracked, label: "pooled vs none", metric: tracked_share_all, a: pooled, b: none, test: wilcoxon, per: team}
  - {table: tracked, label: "assigned vs pooled", metric: tracked_share_all, a: assigned, b: pooled, test: wilcoxon, per: team}
  - {table: tracked, label: "optimal vs pooled", metric: tracked_share_all, a: optimal, b: pooled, test: wilcoxon, per: team}
  - {table: tracked, label: "optimal vs assigned", metric: tracked_share_all, a: optimal, b: assigned, test: wilcoxon, per: team}
