"""Controller design: LQR+I (lqrd semantics), Kalman filter (kalmd semantics), cascade PI+notch / PID.

Sign convention (one module owns it, :mod:`nanotune.design.controller`): the
controller computes ``u = K [...]`` as in the main paper's eq. (16), i.e.
``K = -K_lqr``.
"""
