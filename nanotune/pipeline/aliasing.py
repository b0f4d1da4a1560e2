"""The continuous error above the Nyquist frequency (hybrid domain): its budget and a bound on the tail."""

from __future__ import annotations

import numpy as np

from nanotune.analysis.loop import close_loop
from nanotune.deb.integrate import Budget, error_budget
from nanotune.design.controller import DiscreteController
from nanotune.noise.sources import SAMPLED_LOCATIONS, source_psd

#: the continuous error above the Nyquist frequency is integrated up to this multiple of it
ABOVE_NYQUIST_FACTOR = 10
#: points per sampling period of that integration (the spectrum repeats with f_s)
POINTS_PER_PERIOD = 400


def above_nyquist_budget(system, ctrl: DiscreteController) -> tuple[Budget, float | None]:
    """The continuous error's budget from ``f_N`` to ``10 f_N`` and a bound on what lies beyond."""
    fN, fs = system.config.f_nyquist_hz, 1.0 / system.Ts
    periods = (ABOVE_NYQUIST_FACTOR - 1) * fN / fs
    f = fN + np.linspace(0.0, periods * fs, int(round(periods * POINTS_PER_PERIOD)) + 1)
    f[0] *= 1 + 1e-9  # just above Nyquist (the hold's response is exact there too)
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(system.sampled.response(f), G_uy, G_ur, tuple({s.location for s in system.sources}),
                    control=False)
    # the set-point trajectory x_d(t) is smooth: above Nyquist only the images of the position, T x_d[k], remain
    cl.sens["reference"] = -cl.T
    # a continuous source's table is not extrapolated above its last frequency here (holding its end value
    # would give a flat spectrum without end); sampled sources repeat their band [0, f_N]
    psd = {s.name: source_psd(s, f, system.Ts, True) if s.location in SAMPLED_LOCATIONS else s.psd.beyond_table(f)
           for s in system.sources}
    bud = error_budget(cl, system.sources, f[0], f[-1], psd)
    # the tail: average PSD over each of the last two periods, a power law through them, integrated to infinity
    tot = bud.psd_x["total"]
    n = POINTS_PER_PERIOD
    p1, p2 = np.mean(tot[-2 * n:-n]), np.mean(tot[-n:])
    f1m, f2m = np.mean(f[-2 * n:-n]), np.mean(f[-n:])
    if p1 <= 0 or p2 <= 0:
        return bud, 0.0
    alpha = -np.log(p2 / p1) / np.log(f2m / f1m)
    tail = float(np.sqrt(p2 * f[-1] / (alpha - 1))) if alpha > 1 else None
    return bud, tail
