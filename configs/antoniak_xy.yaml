# Antoniak et al.: XY flexure nanopositioning stage, x axis, discrete control at 10 kHz.
# Plant G_xx of eq. (1), 11th order, given here as its second-order factors (never as the
# expanded polynomial: coefficients reach 1e34 there and the companion realisation is useless).
# Units as in the paper (input V, output in the sensor's unit); the budget below is therefore
# in that unit too.
# Controller "original" = eq. (2), C(s) = 260 (s + 100)^2 / (s (s + 2000)(s + 3000)), discretised by
# Tustin at 10 kHz (the printed C(z) of eq. (3) is rounded and does not stabilise the plant).
# Bandwidth: the first frequency where |S| rises through -3 dB (analysis.bandwidth: s).
# The five rows of the paper's Table I side by side with nanotune's: docs/configs.md.

plant:
  kind: transfer_function
  gain: -8.38e+6
  sections:
    - {num: [1.0], den: [1.0, 5.77, 1.164e+4]}
    - {num: [1.0, 21.12, 2.28e+4], den: [1.0, 24.43, 3.14e+4]}
    - {num: [1.0, 11.27, 1.58e+6], den: [1.0, 17.50, 1.54e+6]}
    - {num: [1.0, 3.25, 4.72e+6], den: [1.0, 6.99, 4.49e+6]}
    - {num: [1.0, 20.72, 6.71e+6], den: [1.0, 14.76, 7.04e+6]}
    - {num: [1.0, -7500.0], den: [1.0, 7500.0]}
  V_s: 22.0                         # V, the motors' limit

sampling:
  Ts: 1.0e-4                        # s (10 kHz)

noise:
  - name: sensor
    location: position_sensor
    white: 1.0e-20                  # (unit)^2/Hz
    description: ASSUMED sensor noise floor; the paper gives none.

controllers:
  original:
    kind: transfer_function
    zeros: [-100.0, -100.0]
    poles: [0.0, -2000.0, -3000.0]
    gain: 260.0
    discretization: {method: tustin}

  # The root-locus design of eq. (13), as printed: C(z) = 0.14 (z - 0.994)(z - 0.976)/((z - 1)(z + 0.2)(z - 0.8)).
  classical:
    kind: transfer_function
    Ts: 1.0e-4
    zeros: [0.994, 0.976]
    poles: [1.0, -0.2, 0.8]
    gain: 0.14

  # Sec. III-D: the paper's Q and R (on its 8th-order fitfrd model, not printed) applied to the
  # 8-state balanced truncation of the printed plant; every plant state measured (for analysis).
  lqr:
    kind: lqr
    Q: [1000, 750, 1, 1000, 1000, 1, 1, 1]
    R: 200
    model: {order: 8}

  # Sec. III-E: the same LQR on a Kalman filter of the position measurement (W, V as printed).
  lqg:
    kind: lqg
    Q: [1000, 750, 1, 1000, 1000, 1, 1, 1]
    R: 200
    W: [0.2, 0.3, 1.0, 1.0, 0.1, 0.1, 0.15, 0.1]
    V: 15000
    model: {order: 8}

  # Sec. II-F / III-F: mixed sensitivity with W1 120 dB -> -6 dB, W3 = 1/W1, W2 20 dB -> -20 dB, all
  # crossing 0 dB at one frequency; 668 rad/s is the paper's choice (the sweep
  # configs/sweeps/antoniak_hinf.yaml repeats Fig. 11). Synthesised on the sampled plant (w-plane).
  hinf:
    kind: mixsyn
    W1: {dc_gain_db: 120, hf_gain_db: -6, crossover_rad_s: 668}
    W2: {dc_gain_db: 20, hf_gain_db: -20, crossover_rad_s: 668}
    W3: inverse_W1

analysis:
  grid: {f_min_hz: 0.1, points: 4000}
  f1_hz: 1.0
  domain: hybrid
  bandwidth: s

targets:
  f3db_hz: 44.0
