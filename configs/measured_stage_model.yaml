# Your own stage, modelled: the piezo flexure stage of measured_stage.yaml, fitted and tuned.
#
# The plant is what `nanotune fit configs/measured_stage.yaml --model modal` gives from the
# unloaded measurement (configs/data/measured_stage_unloaded.csv, SYNTHETIC): two modes, the
# amplifier's pole as a fitted actuator lag, and the computation delay, with the states named in
# `nanotune describe` (mode1.q [m], mode1.v [m/s], ..., lag.u [V]) -- the weights below act on them.
# The fit was through the exact hold (measured: sampled), so delay_s is the target's one sample
# of computation delay, not the hold's half sample. tests/test_fit_modal.py checks that the fit
# still gives these values.
#
# An lqg_i tuned on the model is held to both measurements (targets.measured_frf): every margin
# constraint is the worst over the model and the unloaded and loaded FRFs, and the design must be
# stable on each by the Nyquist criterion. Then `nanotune export --check` exports it.

plant:
  kind: modal
  modes:
    - {f_hz: 780.00, zeta: 0.012000, gain: 1.0000e-6}      # Hz, 1, m/V (static compliance)
    - {f_hz: 2900.0, zeta: 0.020001, gain: -5.9985e-8}     # opposite sign: the antiresonance between
  rigid_body: null
  lag_hz: 6007.7               # Hz, the amplifier's pole
  delay_s: 5.0034e-5           # s, one sample of computation delay
  V_s: 10.0                    # V, DAC range

sampling:
  Ts: 5.0e-5                   # s (20 kHz)

noise:
  - name: capacitive_sensor
    location: position_sensor
    white: 2.0e-21             # m^2/Hz (4.5 nm rms over the 10 kHz band, before the loop)
    band_hz: [0.0, 1.0e+4]
  - name: dac
    location: input_voltage
    quantization: {lsb: 3.05e-4}   # V: 16 bit over +-10 V

controllers:
  lqg_i:
    kind: lqg_i
    # q: [mode1.q, mode1.v, mode2.q, mode2.v, lag.u, z_I] (describe lists each entry's unit)
    q: [1.0e+12, 1.0e+3, 1.0e+12, 1.0, 1.0e-3, 1.0e+17]
    qn: [1.0e-14, 1.0e-6, 1.0e-16, 1.0e-8, 1.0e-4]
    rn: [1.0e-21]              # m^2 s: the sensor's white noise
  notch_integral:              # the model-free design of measured_stage.yaml, for comparison
    kind: transfer_function
    num: [1.2e+9, 1.41145475e+11, 2.88224031e+16]
    den: [1.0, 6861.2384, 24018669.27, 0.0]
    discretization: {method: tustin, prewarp_hz: 780.0}

targets:
  f3db_hz: 700.0
  x_rms_max_m: 1.5e-9
  modulus_margin_min: 0.5
  measured_frf:
    files: [data/measured_stage_unloaded.csv, data/measured_stage_loaded.csv]
    measured: sampled

analysis:
  grid: {f_min_hz: 0.5}
