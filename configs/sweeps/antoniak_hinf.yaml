# Antoniak et al., Fig. 11: the mixed-sensitivity design for crossovers (XOF) of the weights from
# 150 to 3000 rad/s; W1 and W2 cross 0 dB at the XOF and W3 = 1/W1 follows W1.
# The paper's requirements select the designs; the best is the one with the highest bandwidth
# (the first rise of |S| through -3 dB, as the paper reads it).
# Run: nanotune sweep configs/sweeps/antoniak_hinf.yaml   (the best job is printed and in summary.json)
base: ../antoniak_xy.yaml
command: budget
options: {controller: [hinf]}
cases:
  - {controllers.hinf.W1.crossover_rad_s: 150, controllers.hinf.W2.crossover_rad_s: 150}
  - {controllers.hinf.W1.crossover_rad_s: 300, controllers.hinf.W2.crossover_rad_s: 300}
  - {controllers.hinf.W1.crossover_rad_s: 450, controllers.hinf.W2.crossover_rad_s: 450}
  - {controllers.hinf.W1.crossover_rad_s: 668, controllers.hinf.W2.crossover_rad_s: 668}
  - {controllers.hinf.W1.crossover_rad_s: 1000, controllers.hinf.W2.crossover_rad_s: 1000}
  - {controllers.hinf.W1.crossover_rad_s: 1500, controllers.hinf.W2.crossover_rad_s: 1500}
  - {controllers.hinf.W1.crossover_rad_s: 2000, controllers.hinf.W2.crossover_rad_s: 2000}
  - {controllers.hinf.W1.crossover_rad_s: 3000, controllers.hinf.W2.crossover_rad_s: 3000}
require:
  controllers.hinf.stable: {min: 1}
  controllers.hinf.s_peak_db: {max: 6.0}
  controllers.hinf.gain_margin_db: {min: 10.0}
  controllers.hinf.phase_margin_deg: {min: 30.0}
best: {key: controllers.hinf.bandwidth_s_hz, goal: max}
gate: false
