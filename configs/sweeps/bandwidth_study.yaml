# Design study: tune LQG+I for bandwidth targets from 400 to 1000 Hz; the scatter plot
# (results/bandwidth_study/scatter.png) is the bandwidth / rms trade-off curve.
base: ../pechgraber2024.yaml
command: optimize
options: {controller: lqg_i, starts: 1, max_iter: 300}
grid:
  targets.f3db_hz: [400.0, 500.0, 600.0, 700.0, 800.0, 900.0, 1000.0]
require:
  f3db_hz: {min: 380}
  stable: {min: 1}
