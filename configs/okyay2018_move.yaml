# Okyay, Erkorkmaz & Khamesee (Precision Eng. 2018), Sec. 5: the trajectory test of the x axis.
# "A jerk limited cubic acceleration profile trajectory" with F = 3 mm/s, A = 3 mm/s^2, J = 12 mm/s^3;
# during the constant feedrate the control error sits at the encoder's periodic error,
# F / 4 um = 750 Hz and its harmonics (Table 7: 13.81 / 23.57 nm at 750 / 1500 Hz uncompensated,
# 1.38 / 2.78 nm with Heydemann compensation), within +-45 nm (+-15 nm compensated).
# The loop, the plant and the noise are those of okyay2018.yaml (the plant ASSUMED there, see it).
# ASSUMED here: the move's distance (15 mm, constant feedrate from 1.25 to 5 s), the encoder's
# signal imperfections (an offset of 2.4 % on A and 2.5 % more amplitude on B: about 15 and 8 nm at
# the first two harmonics, the size of the paper's), and an acceleration feedforward from the model.
#   nanotune simulate configs/okyay2018_move.yaml --reference move
#   nanotune simulate configs/okyay2018_move.yaml --reference move --encoder-correction encoder.json

plant:
  kind: transfer_function
  num: [1.33437e+9]                            # K w_a^2
  den: [1.0, 1.14354e+4, 6.67185e+7, 0.0, 0.0]  # s^2 (s^2 + 2 zeta_a w_a s + w_a^2)
  V_s: 10.0                                    # V, DAC range

sampling:
  Ts: 5.0e-5                                   # s (20 kHz)

noise:
  - name: encoder
    location: position_sensor
    white: 1.9e-22                             # m^2/Hz = 1.9e-4 nm^2/Hz (eq. 2)
    band_hz: [0.0, 1.0e+4]
  - name: dac
    location: input_voltage
    quantization: {lsb: 0.305e-3}              # V
  - name: encoder_periodic
    location: position_sensor
    periodic:
      feedrate_m_s: 3.0e-3                     # the move's feedrate (the budget's lines at rest)
      period_m: 4.0e-6                         # signal period of the scale
      signals: {a: 1.0, b: 1.0248, phase_rad: 0.0, offset_a: 0.02385, offset_b: 0.0}
    description: the encoder's interpolation error from its A/B signal imperfections (ASSUMED, see above)

reference:
  kind: move
  distance_m: 0.015                            # m (ASSUMED)
  v_max: 3.0e-3                                # m/s   (F)
  a_max: 3.0e-3                                # m/s^2 (A)
  j_max: 12.0e-3                               # m/s^3 (J)
  dwell_s: 0.2

feedforward:
  acceleration: auto                           # the plant's mass term 1/K (the current loop's lag is left)

controllers:
  lead_lag:
    kind: lead_lag
    K_p: 5.6165e+6                             # V/m
    lead: {T: 2.5165e-3, D: 0.019752}
    lag: {T: 3.5368e-3, D: 100.0}
    discretization: {method: tustin}

analysis:
  grid: {f_min_hz: 0.1, points: 3000}
  f1_hz: 1.0
  domain: hybrid

targets:
  f3db_hz: 450.0
