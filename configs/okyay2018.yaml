# Okyay, Erkorkmaz & Khamesee: long-stroke linear nano-positioner, x axis (Precision Eng. 2018).
# What the text gives: position loop crossover 450 Hz with a lead/lag controller, eq. (7)
# (lag D_d = 100 with its zero at Zc/10; a lead recovering 74 deg at the crossover; PM 40 deg),
# 20 kHz sampling (Nyquist 10 kHz), Tustin discretisation, current loops of about 1 kHz,
# encoder broadband noise 1.9e-4 nm^2/Hz up to 10 kHz, DAC quantisation of 0.305 mV (7.8e-13 V^2/Hz),
# and the smoothed 200 nm step trajectory used as reference.
# ASSUMED (Tables 2 and 5 lost their symbols in extraction, the plant is not recoverable):
#  - plant = double integrator times the closed current loop:
#      G_p(s) = K / s^2 * w_a^2 / (s^2 + 2 zeta_a w_a s + w_a^2)
#    with K = K_a K_f / m = 20 m s^-2 V^-1 and a current loop of w_a = 2 pi 1.3 kHz, zeta_a = 0.7
#    (1.3 kHz so that the lead/lag below gives the paper's 40 deg phase margin at 450 Hz);
#  - lead D_a = (1 - sin 74deg)/(1 + sin 74deg) = 0.01975 centred at 450 Hz: T_a = 1/(w_c sqrt(D_a));
#    lag T_d = 1/(2 pi 45 Hz), D_d = 100; K_p sets |L(j 2 pi 450 Hz)| = 1 in continuous time.
#  - the step timing of the reference trajectory (data/make_okyay_reference.py).
# The paper's DEB gives an actual positioning error of 0.682 nm rms; with this assumed plant the
# figures differ -- the config reproduces the method (control and actual error side by side), not
# the paper's hardware.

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
    quantization: {lsb: 0.305e-3}              # V: LSB^2/12 over 0..f_N = 7.8e-13 V^2/Hz
  - name: encoder_periodic
    location: position_sensor
    periodic: {feedrate_m_s: 3.0e-3, period_m: 4.0e-6, harmonics_m: [15.0e-9, 8.0e-9]}
    description: >-
      ASSUMED amplitudes of the encoder's uncorrected interpolation error at the paper's 3 mm/s over the
      4 um signal period (750 Hz and 1.5 kHz): the paper reports about +-45 nm of control error without
      compensation and gives no harmonic amplitudes. `nanotune encoder fit` measures them from A/B
      records (use periodic: {from: encoder.json}).
  - name: reference
    location: reference
    timeseries: {file: data/okyay_reference.csv, column: x_ref_m, time_column: time_s, nperseg: 20000}
    description: PSD of the smoothed 200 nm step trajectory (Welch, Hann window, density scaling)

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
