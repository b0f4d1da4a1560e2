# Eielsen, Fleming & Gravdahl: damping PI control of a piezo nanopositioner (x axis).
# Plant eq. (3): G(s) = b0 / (s^2 + a1 s + a0) with b0 = 2.81e6 um s^-2 V^-1 = 2.81 m s^-2 V^-1,
# a0 = 2.08e7 s^-2, a1 = 79.4 s^-1 (zeta 8.72e-3, resonance 725 Hz). SI units throughout:
# k_p = 1 V/um = 1e6 V/m, k_i = 7050 V s^-1 um^-1 = 7.05e9 V/(m s).
# The paper tunes and reports margins in continuous time (eigenvalue loci, Figs. 6-9), with the
# anti-aliasing and reconstruction Butterworth filters W_a = W_r part of the loop W_a C W_r G:
# analysis.domain is therefore "continuous". The real-time loop runs at 100 kHz (f_n = 50 kHz).

plant:
  kind: transfer_function
  num: [2.81]                       # m s^-2 V^-1
  den: [1.0, 79.4, 2.08e+7]
  V_s: 100.0                        # V, amplifier range +-100 V

sampling:
  Ts: 1.0e-5                        # s (100 kHz)

filters: {}                         # W_a and W_r belong to the damping_pi controller

noise:
  - name: sensor
    location: position_sensor
    white: 4.0e-22                  # m^2/Hz (20 pm/sqrt(Hz))
    description: ASSUMED capacitive-gauge noise floor; the paper gives no number.

controllers:
  optimal:                          # the paper's optimum of eq. (22)
    kind: damping_pi
    k_p: 1.0e+6                     # V/m
    k_i: 7.05e+9                    # V/(m s)
    cutoff_hz: 728.0
  optimal_rc:                       # Sec. III-E: the optimal PI with the plug-in repetitive controller
    kind: damping_pi
    k_p: 1.0e+6
    k_i: 7.05e+9
    cutoff_hz: 728.0
    repetitive:
      f_p_hz: 200.0                 # the scan of Fig. 13 (simulate --f-p sets another)
      q: {order: 6, cutoff_hz: 2000.0}
      w_t: {order: 6, k_t: 0.3, cutoff_hz: 550.0}   # k_t: DC gain of W_T^-1 (the paper's convention)
      delta_s: auto                 # eq. (27) for the modified triangle (Table I)
      reference: {shape: triangle, smooth: 0.1}
  nominal:                          # filters at the Nyquist frequency, k_i matched for the gain margin
    kind: damping_pi
    k_p: 1.0e+6
    k_i: 1.5e+8
    cutoff_hz: 5.0e+4

analysis:
  grid: {f_min_hz: 0.1, f_max_hz: 5.0e+4, points: 3000}
  f1_hz: 1.0
  domain: continuous
  bandwidth: s                      # the paper reads its bandwidth off |S|

targets:
  f3db_hz: 100.0
