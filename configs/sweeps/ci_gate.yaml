# CI gate: the budget over plant variants (mass, stiffness, coil resistance) with requirements.
# Run: nanotune sweep configs/sweeps/ci_gate.yaml   (exit 0 only if every job meets every requirement)
base: ../pechgraber2024.yaml
command: budget
options: {controller: [lqg_i, cc_kf]}
grid:
  plant.m: [0.042, 0.047, 0.052]
  plant.R_vca: [5.0, 5.36, 5.8]
cases:
  - {plant.k: 4100.0}
  - {plant.k: 4600.0}
require:
  controllers.lqg_i.stable: {min: 1}
  controllers.lqg_i.f3db_hz: {min: 600, max: 800}
  controllers.lqg_i.rms_m.total: {max: 1.0e-9}
  controllers.lqg_i.t_peak_db: {max: 1.0}
  controllers.cc_kf.stable: {min: 1}
  controllers.cc_kf.rms_m.total: {max: 1.0e-9}
