# The paper's published numbers (Mottaghi & Vaughan), each table with the section it comes from.
# Read by fleet/tools/experiments/paper.py; an experiment file refers to a row as "table.row"
# (e.g. table1.pose). Figure 13 prints no numbers: its rows are derived from Tables 1 and 2
# (before = Table 1 / limit, after = (Table 2 - Table 1) / limit), as the paper's text says.
table1:
  source: Section 5.3 (experiment B1), Table 1
  title: Time that the searchers had no observation before the first observation of the target
  metric: first_seen_s
  per: robot  # "two robots in 10 trials ... (20 samples for each experiment in total)"
  test: t-test, kind not stated; p against No coordination
  limit_s: 300.0  # "10 trials of five minutes of tracking" (section 5.3)
  n: 20
  baseline: none
  rows:
    none:
      label: No coordination
      mean_s: 175.7
      sd_s: 99.5
      p: null
    pose:
      label: Shared observation and pose
      mean_s: 106.5
      sd_s: 85.3
      p: 0.0076
    particles:
      label: Shared observation, pose and particles
      mean_s: 85.7
      sd_s: 54.5
      p: 0.0009
table2:
  source: Section 5.3 (experiment B1), Table 2
  title: The total time that the searchers had no observation of the target
  metric: unobserved_s
  per: robot
  test: t-test, kind not stated; p against No coordination
  limit_s: 300.0
  n: 20
  baseline: none
  rows:
    none:
      label: No coordination
      mean_s: 215.8
      sd_s: 70.3
      p: null
    pose:
      label: Shared observation and pose
      mean_s: 164.6
      sd_s: 63.7
      p: 0.0208
    particles:
      label: Shared observation, pose and particles
      mean_s: 153.4
      sd_s: 53.3
      p: 0.0046
table3:
  source: Section 5.4 (experiment B2), Table 3
  title: Wilcoxon test results for checking the difference between coordinated and non-coordinated cases
    for different population sizes
  metric: first_seen_s
  per: team  # the time taken to locate the target; the trial ends when found or at 400 s
  test: wilcoxon
  limit_s: 400.0
  n_trials: 50
  a: coordinated (comms.mode pose)
  b: uncoordinated (comms.mode none)
  rows:
    '4':
      label: Four
      z: -4.518
      p: 0.0
      neg_ranks: 59.0
      pos_ranks: 682.0
    '3':
      label: Three
      z: -2.54
      p: 0.011
      neg_ranks: 234.5
      pos_ranks: 626.5
    '2':
      label: Two
      z: -0.942
      p: 0.346
      neg_ranks: 475.0
      pos_ranks: 653.0
table4:
  source: Section 5.4 (experiment B2), Table 4
  title: Pairwise Wilcoxon test results to check if there is any advantage in increasing the population
    size
  metric: first_seen_s
  per: team
  test: wilcoxon
  limit_s: 400.0
  n_trials: 50
  a: the larger team (coordinated)
  b: the smaller team (coordinated; one robot alone has no one to coordinate with)
  rows:
    4v3:
      label: 4 vs. 3
      z: -4.283
      p: 0.0
      neg_ranks: 170.5
      pos_ranks: 1005.5
    4v2:
      label: 4 vs. 2
      z: -4.949
      p: 0.0
      neg_ranks: 105.5
      pos_ranks: 1070.5
    4v1:
      label: 4 vs. 1
      z: -6.144
      p: 0.0
      neg_ranks: 1.0
      pos_ranks: 1274.0
    3v2:
      label: 3 vs. 2
      z: -2.241
      p: 0.025
      neg_ranks: 369.5
      pos_ranks: 806.5
    3v1:
      label: 3 vs. 1
      z: -4.614
      p: 0.0
      neg_ranks: 159.5
      pos_ranks: 1115.5
    2v1:
      label: 2 vs. 1
      z: -3.171
      p: 0.002
      neg_ranks: 309.0
      pos_ranks: 966.0
figure13:
  source: Section 5.3 (experiment B1), Figure 13, derived from Tables 1 and 2
  title: Mean % of the trial before the first sighting and unobserved after it
  note: the figure prints no numbers; the text says its two areas add up to Table 2's total and the light
    one is Table 1's, so before = Table 1 / 300 s, after = (Table 2 - Table 1) / 300 s
  per: robot
  limit_s: 300.0
  derived_from:
    before: table1
    unobserved: table2
figure15:
  source: Section 5.4 (experiment B2), Figure 15
  title: Histograms of the time spent finding the target, per team size, with and without coordination
  metric: first_seen_s
  per: team
  note: histograms only; no numbers printed
