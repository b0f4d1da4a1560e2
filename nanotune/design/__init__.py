"""Controller design, arrays in and a :class:`~nanotune.design.controller.DiscreteController` out.

LQR+I and the Kalman filter (``lqrd``/``kalmd`` semantics, :mod:`.lqgi`), the cascades (:mod:`.cascade`),
single loops (:mod:`.siso`), loop shapes of blocks (:mod:`.loopshape`, their gradient :mod:`.shapegrad`),
discrete LQR/LQG (:mod:`.statefb`), H-infinity mixed sensitivity (:mod:`.hinf`) and the plug-in
repetitive controller (:mod:`.repetitive`).

Sign convention (one module owns it, :mod:`nanotune.design.controller`): the
controller computes ``u = K [...]`` as in the main paper's eq. (16), i.e.
``K = -K_lqr``.
"""
