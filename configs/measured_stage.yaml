# Your own stage, measured: a piezo flexure stage known only through two measured FRFs.
#
# The FRFs (configs/data/measured_stage_unloaded.csv and _loaded.csv, SYNTHETIC: written by
# configs/data/make_measured_stage.py, which documents the experiment and the stage behind them)
# were estimated by `nanotune frf` from a periodic multisine that `nanotune excite` generated,
# recorded on a 20 kHz real-time target from its DAC command u [V] to its sampled capacitive-sensor
# position x [m]. Such an FRF already contains the zero-order hold, the computation delay and any
# anti-aliasing filter: `measured: sampled`, and the config gives no filters.
#
# Three controllers that need no model are checked on both measurements (the figures are the worst
# case over the files, per file in budget.json "measurements"): a plain integral controller; the
# same with a notch on the first mode, tuned by hand on the unloaded stage (780 Hz) -- the payload
# moves the mode to 690 Hz, and the notch's margins show what that costs; and a loop-shaping
# controller tuned by `nanotune optimize` on both files at once, no model: gain margin 13 dB and
# modulus margin 0.74 on both. Stability is the Nyquist criterion on the measured loop (the stage
# is open-loop stable: open_loop_unstable 0).
#
# Next step: `nanotune export` of the loop shape; or `nanotune fit --model modal` for a model to
# tune an lqg_i on, with targets.measured_frf to hold that design to these measurements.

plant:
  kind: frd
  files: [data/measured_stage_unloaded.csv, data/measured_stage_loaded.csv]
  measured: sampled            # from the command value to the sampled measurement
  open_loop_unstable: 0
  integrators: auto            # estimated from the lowest half decade (0 for this stage)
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
  integral:
    kind: pid
    k_i: 6.0e+7                # V/(m s): limited by the first mode's peak (gain margin)
  notch_integral:
    kind: transfer_function    # k_i/s times a notch at 780 Hz (zeta 0.012 -> 0.7)
    num: [1.2e+9, 1.41145475e+11, 2.88224031e+16]
    den: [1.0, 6861.2384, 24018669.27, 0.0]
    discretization: {method: tustin, prewarp_hz: 780.0}
  loop_shaping:                # gain, integral action, one notch over both modes, a low-pass: tuned on both files
    kind: loop_shaping         # by `nanotune optimize THIS --controller loop_shaping` (model-free, every target
    blocks:                    # met on both); `nanotune init frd --crossover-hz 100` wrote its start
      - {type: gain, k: {value: 4.576e+04, vary: true, min: 2.67e+04, max: 4.271e+05}}             # V/m
      - {type: integrator, f_hz: {value: 2321, vary: true, min: 250, max: 2500}}                   # Hz, (s + w)/s
      - {type: notch, f_hz: {value: 730.6, vary: true, min: 622.3, max: 842},                       # Hz: 690 ... 780
         depth_db: {value: 80, vary: true, min: 3, max: 80}, width_hz: {value: 1830, vary: true, min: 366.1, max: 1830}}
      - {type: low_pass, f_hz: {value: 4500, vary: true, min: 200, max: 4500}, zeta: {value: 1.2, vary: true, min: 0.3,
                                                                                       max: 1.2}}

analysis:
  grid: {f_min_hz: 0.5}        # the measurement starts at 0.5 Hz
  f1_hz: 1.0
  f2_hz: 9900.0                # the last measured line
  domain: hybrid

targets:                       # of `nanotune optimize` on the measurement: on both files
  f3db_hz: null                # no bandwidth term: the crossover is the target
  x_rms_max_m: null
  crossover_hz: {limit: 100.0, hard: true}   # Hz, the first fall of |L| through 0 dB
  gain_margin_min_db: 6.0
  modulus_margin_min: 0.5      # |S| at most 6 dB
  phase_margin_min_deg: 45.0
  notch_depth_db_max: -10.0    # dB, |L| over every resonance above the crossover
