# Antoniak et al.: XY flexure nanopositioning stage, x axis, discrete control at 10 kHz.
# Plant G_xx of eq. (1), 11th order, given here as its second-order factors (never as the
# expanded polynomial: coefficients reach 1e34 there and the companion realisation is useless).
# Units as in the paper (input V, output in the sensor's unit); the budget below is therefore
# in that unit too.
# Controller "original" = eq. (2), C(s) = 260 (s + 100)^2 / (s (s + 2000)(s + 3000)), discretised by
# Tustin at 10 kHz (the printed C(z) of eq. (3) is rounded and does not stabilise the plant).
# Bandwidth: the first frequency where |S| rises through -3 dB (analysis.bandwidth: s).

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

analysis:
  grid: {f_min_hz: 0.1, points: 4000}
  f1_hz: 1.0
  domain: hybrid
  bandwidth: s

targets:
  f3db_hz: 44.0
