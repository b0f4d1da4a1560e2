# The stage of the constraints issue tuned to 500 Hz without constraints (nanotune optimize tests/data/stage500.yaml,
# before the hybrid loop was closed through the exact sampled measurement path): a design with a tiny
# modulus margin that amplifies noise near Nyquist. Test data of tests/test_error_kinds.py.
plant:
  kind: vca_stage
  model: constant_inductance
  R_vca: 3.5
  G: 1.0
  R_p: 10000000.0
  L1: 2.2e-05
  R_L1: 0.05
  C1: 1.0e-06
  R_C1: 0.01
  C_s1: 1.0e-06
  R_s1: 10.0
  N: 100
  R_m: 8333000.0
  k_m: 9.0
  m: 0.08
  k: 12000.0
  d: 15.0
  V_s: 24.0
sampling:
  Ts: 5.0e-05
noise:
- name: pos_sensor
  location: position_sensor
  white: 2.5e-19
- name: cur_sensor
  location: current_sensor
  white: 1.0e-12
- name: floor
  location: output_disturbance
  table:
  - [1, 1.0e-16]
  - [10, 1.0e-18]
  - [60, 1.0e-19]
  - [100, 1.0e-21]
  - [1000, 1.0e-25]
controllers:
  lqg:
    kind: lqg_i
    q: [21726267026.655293, 1.9881384334286554e+17, 0.731200970618523, 0.0997880256627154, 0.1585946965360507, 0.3152483001693891,
      2.2480151969110433e+21]
    R: 1.0
    qn: [16.049113714966413, 17759.383567540033, 2.4999999999999994e-06, 1.3500000000000013e-06, 1.769999999999999e-06, 1.75e-06]
    rn: [3.1251318240389404e-12, 0.007897117641006198]
targets:
  f3db_hz: 500
  x_rms_max_m: 1.5e-08
  w2: 1.0e-09
