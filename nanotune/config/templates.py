"""Commented starter configs of ``nanotune init``: every key with its unit; each runs ``nanotune budget`` as it is."""

from __future__ import annotations

VCA_STAGE = """\
# nanotune starter config: a voice-coil stage on a switched amplifier (Pechgraber et al.), SI units.
# Run: nanotune budget THIS.yaml      Reference of every key: docs/configuration.md
plant:
  kind: vca_stage
  model: eddy_current     # eddy_current (7 states) | constant_inductance (6) | vca_only (4: coil + mechanics)
  L1: 22.5e-6             # H, output-filter inductance per side (or L_eq: the one-sided equivalent)
  R_L1: 0.07              # Ohm, its resistance per side
  C1: 15.0e-6             # F, filter capacitance per side
  R_C1: 0.01              # Ohm
  C_s1: 21.0e-6           # F, snubber capacitance per side
  R_s1: 1.35              # Ohm
  R_vca: 5.36             # Ohm, coil resistance
  G: 1.98e+3              # 1/Ohm, eddy-current magnetic inductance
  N: 243                  # coil windings
  R_p: 1.0e+8             # 1/H, parallel reluctance
  R_m: 3.47e+7            # 1/H, main reluctance
  k_m: 12.87              # N/A, motor constant
  m: 47.0e-3              # kg, mover mass
  k: 4.1e+3               # N/m, flexure stiffness
  d: 8.79                 # N s/m, damping
  V_s: 16.0               # V, supply (the actuator limit)
sampling: {Ts: 2.0e-5}    # s
filters:                  # first-order anti-aliasing low-passes (null: none)
  current: {cutoff_hz: 1.0e+5}
  position: {cutoff_hz: 1.0e+5}
noise:                    # one-sided PSDs: A^2/Hz (current), m^2/Hz (position), V^2/Hz (input voltage)
  - {name: current_sensor, location: current_sensor, white: 6.0e-12, aliasing: {cutoff_hz: 1.0e+5}}
  - {name: position_sensor, location: position_sensor, white: 1.0e-24}
controllers:
  lqg_i:                  # LQR + integrator + Kalman filter; weights in the plant's state order (nanotune describe)
    kind: lqg_i
    q: [2.6e+8, 4.6e+15, 0.78, 0.17, 0.08, 0.003, 0.44, 2.4e+19]   # 7 states, then the integrator
    R: 1.0                                                         # 1/V^2
    qn: [16.2, 1950.0, 2.5e-6, 1.35e-6, 1.77e-6, 0.97e-6, 1.75e-6] # process noise per state
    rn: [2.3e-12, 0.57]                                            # m^2 s, A^2 s
analysis:
  grid: {f_min_hz: 0.1, points: 2000}   # f_max_hz: Nyquist by default
  f1_hz: 1.0                            # Hz, rms band from f1 to f2 (default Nyquist)
  domain: hybrid                        # hybrid (continuous error) | discrete (sampled) | continuous
targets: {f3db_hz: 700.0, x_rms_max_m: 1.0e-9}   # for nanotune optimize
"""

#: the PID, analysis and targets of the starter configs whose plant is a single-output model
PID_LOOP = """\
controllers:
  pid:
    kind: pid                   # k_p + k_i/s + k_d s/(1 + s T_f) on the position error
    k_p: 50.0                   # V/m
    k_i: 2.0e+4                 # V/(m s)
    k_d: 0.05                   # V s/m
    T_f: 2.0e-4                 # s
    discretization: {method: tustin}
analysis:
  grid: {f_min_hz: 0.1, points: 2000}
  f1_hz: 1.0
  domain: hybrid
  bandwidth: s                  # t: -3 dB of |T| | s: -3 dB rise of |S|
targets: {f3db_hz: 100.0}
"""

TRANSFER_FUNCTION = """\
# nanotune starter config: a plant given as a transfer function from the actuator input (V) to position (m).
# Run: nanotune budget THIS.yaml      Reference of every key: docs/configuration.md
plant:
  kind: transfer_function
  num: [2.0e+3]                 # highest power of s first (or zeros/poles/gain, or sections)
  den: [1.0, 40.0, 4.0e+5]      # a 100 Hz resonance, damping 0.03
  V_s: 10.0                     # V, actuator limit
sampling: {Ts: 1.0e-4}          # s (10 kHz)
noise:
  - {name: sensor, location: position_sensor, white: 1.0e-22}     # m^2/Hz
  - {name: dac, location: input_voltage, quantization: {lsb: 3.05e-4}}   # V: LSB^2/12 over 0..Nyquist
""" + PID_LOOP

STATE_SPACE = """\
# nanotune starter config: a plant given in state space; output 0 is the position (m), input the voltage (V).
# Run: nanotune budget THIS.yaml      Reference of every key: docs/configuration.md
plant:
  kind: state_space
  A: [[0.0, 1.0], [-4.0e+5, -40.0]]   # 1/s (states [x, x_dot])
  B: [[0.0], [2.0e+3]]
  C: [[1.0, 0.0]]                     # position, m
  V_s: 10.0                           # V
sampling: {Ts: 1.0e-4}                # s
noise:
  - {name: sensor, location: position_sensor, white: 1.0e-22}   # m^2/Hz
controllers:
  lead_lag:
    kind: lead_lag                    # Okyay et al. eq. (7): K_p (T s + 1)/(D T s + 1) per section
    K_p: 40.0                         # V/m
    lead: {T: 2.0e-3, D: 0.1}         # s, 1
    lag: {T: 2.0e-2, D: 10.0}
analysis:
  grid: {f_min_hz: 0.1, points: 2000}
  f1_hz: 1.0
  domain: hybrid
  bandwidth: s
targets: {f3db_hz: 100.0}
"""

MODAL = """\
# nanotune starter config: a plant as modes, as `nanotune fit --model modal` writes it from a measured FRF.
# Its states are each mode's displacement (m) and velocity (m/s): `nanotune describe THIS.yaml` lists them.
# Run: nanotune budget THIS.yaml      Reference of every key: docs/configuration.md
plant:
  kind: modal
  modes:
    - {f_hz: 100.66, zeta: 0.0316, gain: 5.0e-3}   # Hz, 1, m/V (static compliance, signed)
    - {f_hz: 1500.0, zeta: 0.01, gain: -2.0e-5}    # a higher mode of opposite sign: an antiresonance below it
  rigid_body: null              # {gain: m/(V s^2)} for a free stage
  delay_s: 5.0e-5               # s, computation and transport delay
  V_s: 10.0                     # V, actuator limit
sampling: {Ts: 1.0e-4}          # s (10 kHz)
noise:
  - {name: sensor, location: position_sensor, white: 1.0e-22}     # m^2/Hz
""" + PID_LOOP

TEMPLATES = {"vca_stage": VCA_STAGE, "transfer_function": TRANSFER_FUNCTION, "state_space": STATE_SPACE,
             "modal": MODAL}
