# Your own stage, measured: a piezo flexure stage known only through two measured FRFs.
#
# The FRFs (configs/data/measured_stage_unloaded.csv and _loaded.csv, SYNTHETIC: written by
# configs/data/make_measured_stage.py, which documents the experiment and the stage behind them)
# were estimated by `nanotune frf` from a periodic multisine that `nanotune excite` generated,
# recorded on a 20 kHz real-time target from its DAC command u [V] to its sampled capacitive-sensor
# position x [m]. Such an FRF already contains the zero-order hold, the computation delay and any
# anti-aliasing filter: `measured: sampled`, and the config gives no filters.
#
# Two controllers that need no model are checked on both measurements (the figures are the worst
# case over the files, per file in budget.json "measurements"): a plain integral controller, and
# the same with a notch on the first mode, tuned on the unloaded stage (780 Hz). The payload moves
# the mode to 690 Hz, and the notch's margins show what that costs. Stability is the Nyquist
# criterion on the measured loop (the stage is open-loop stable: open_loop_unstable 0).
#
# Next step: `nanotune fit --model modal` for a model to tune an lqg_i on, and
# targets.measured_frf to hold that design to these measurements.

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

analysis:
  grid: {f_min_hz: 0.5}        # the measurement starts at 0.5 Hz
  f1_hz: 1.0
  f2_hz: 9900.0                # the last measured line
  domain: hybrid
