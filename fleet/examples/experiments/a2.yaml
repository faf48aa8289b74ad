# The paper's A2 (section 5.2) in simulation: two searchers and no target; the run ends when a
# searcher's cloud is eliminated ("map cleared": the target is not in the unseen space). The map is
# the A1 figure-8 corridors. A target that may be anywhere and as fast as 0.3 m/s outruns two
# searchers at 0.2 m/s on a map with loops (the cloud regrows behind them), so the searchers model a
# slower intruder, 0.1 m/s, as in tests/test_search_scenarios.py; 600 s at most.
name: a2
title: "A2: no target; time until the map is cleared"
source: "Section 5.2"
base: ../configs/demo.yaml
set:
  sim.duration_s: 600
  target.behaviour: none
  controller.prior_speed_mps: 0.1
conditions:
  comms.mode: [none, pose]
trials: 10
seed_base: 1
stop: map_cleared
metrics: [map_cleared_s, distance_m, collisions]
