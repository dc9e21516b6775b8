# The sensitivity of Table I's model rows (1b, 2b) to the metric's weights:
# hrcplan sweep grid problems/grids/sensitivity.yaml --out out/sensitivity
# (docs/experiments.md: "Choosing base_cost and time_weight"). Paths are relative to this file.
scenarios: [../paper.yaml]
runs: 40
seed: 1
vary:
  case: [1, 2]
  model: [true]
  base_cost: [1, 2, 5, 10]
  time_weight: [0, 0.1, 0.125, 0.14, 0.3]
