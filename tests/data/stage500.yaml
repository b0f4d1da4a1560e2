# The voice-coil stage of the constraints issue: a new user's stage tuned to 500 Hz from the shipped
# Table II weights. Unconstrained, the optimum has a modulus margin far below 0.3.
plant: {kind: vca_stage, model: constant_inductance, R_vca: 3.5, G: 1.0, R_p: 1.0e+7,
        L1: 22.0e-6, R_L1: 0.05, C1: 1.0e-6, R_C1: 0.01, C_s1: 1.0e-6, R_s1: 10.0,
        N: 100, R_m: 8.333e+6, k_m: 9.0, m: 0.080, k: 12000.0, d: 15.0, V_s: 24.0}
sampling: {Ts: 5.0e-5}
noise:
  - {name: pos_sensor, location: position_sensor, white: 2.5e-19}
  - {name: cur_sensor, location: current_sensor, white: 1.0e-12}
  - {name: floor, location: output_disturbance,
     table: [[1, 1.0e-16], [10, 1.0e-18], [60, 1.0e-19], [100, 1.0e-21], [1000, 1.0e-25]]}
controllers:
  lqg: {kind: lqg_i, q: [2.6e+8, 4.6e+15, 0.78, 0.17, 0.08, 0.44, 2.4e+19], R: 1,
        qn: [16.2, 1950.0, 2.5e-6, 1.35e-6, 1.77e-6, 1.75e-6], rn: [2.3e-12, 0.57]}
targets: {f3db_hz: 500, x_rms_max_m: 1.5e-8, w2: 1.0e-9}
