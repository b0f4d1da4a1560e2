"""A measured plant (an FRF, no model) in the sampled loop, and stability by the Nyquist criterion.

What a measured FRF contains decides what the loop adds to it:

- ``measured: sampled`` -- from the target's command value to its sampled measurement: the
  zero-order hold, the computation delay and the anti-aliasing filters are inside. The loop
  uses it as it is: ``P_m = P_x = H`` at ``z = e^{j w Ts}`` (the position is the sampled one), and
  no filter or hold is added (the config may not give filters for it).
- ``measured: continuous`` -- an analyser's FRF of the analogue plant. The sampled loop adds the
  input delay ``delay_s``, the hold ``(1 - e^{-j w Ts})/(j w Ts)`` and the anti-aliasing filters, as
  for a model, in the single-frequency approximation (the aliases of the measurement path, which a
  model's exact discretisation carries, cannot be formed from an FRF).

Stability cannot come from poles. It is the Nyquist criterion on the measured loop: with ``P``
open-loop poles outside the unit circle (declared for the plant, counted for the controller)
and ``m`` on it at ``z = 1`` (integrators of plant and controller), the closed loop has
``Z = P - Delta/(2 pi)`` poles outside, where ``Delta`` is the change of ``arg(1 + L)`` once
around the unit circle, passing ``z = 1`` outside: twice the change over the measured band plus
``-m pi`` for the detour (:func:`nyquist_count`). The count is exact if the band reaches from
where the integrators dominate to the Nyquist frequency; beyond the last measured point the loop
is unknown, and a loop still large there makes the verdict unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.analysis.loop import PlantResponse

#: beyond the last measured point the loop is assumed to stay below this (else the verdict is unknown)
END_LOOP_GAIN = 0.3


@dataclass(frozen=True)
class MeasuredPlant:
    """A plant known by its FRF only, with what the sampled loop adds to it.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Measured frequencies, Hz (the analysis grid).
    H : numpy.ndarray
        Position per input there (m/V).
    Ts : float
        Sample time, s.
    measured : {"sampled", "continuous"}
        What the FRF contains (see the module docstring).
    domain : str
        The analysis domain.
    delay_s : float
        An input delay the measurement does not contain (continuous measurements), s.
    filter_hz : tuple
        Anti-aliasing filter cut-off of the position measurement (continuous measurements), Hz or ``None``.
    file : str
        Where the FRF comes from.
    integrators : int
        Poles of the plant at ``s = 0`` (``z = 1``).
    unstable : int
        Poles of the plant outside the unit circle (right half plane).
    """

    f_hz: np.ndarray
    H: np.ndarray
    Ts: float
    measured: str = "sampled"
    domain: str = "hybrid"
    delay_s: float = 0.0
    filter_hz: tuple = (None,)
    file: str = ""
    integrators: int = 0
    unstable: int = 0

    ny = 1
    state_outputs = False

    @property
    def continuous(self) -> bool:
        """Whether the loop is analysed in continuous time."""
        return self.domain == "continuous"

    @property
    def n_inputs(self) -> int:
        """Signals a controller may use: the position measurement."""
        return 1

    def response(self, f_hz: np.ndarray) -> PlantResponse:
        """The plant paths at measured frequencies (``f_hz`` must be among them).

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz (a subset of :attr:`f_hz`).

        Returns
        -------
        PlantResponse
            The paths of :func:`~nanotune.analysis.loop.close_loop`.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        idx = np.searchsorted(self.f_hz, f_hz)
        if np.any(idx >= self.f_hz.size) or not np.allclose(self.f_hz[np.minimum(idx, self.f_hz.size - 1)], f_hz,
                                                            rtol=1e-12, atol=0):
            raise ValueError("a measured plant is known at its measured frequencies only")
        H = self.H[idx]
        one = np.ones_like(H)
        if self.measured == "sampled":
            return PlantResponse(f_hz, H[:, None], one[:, None], H, H[:, None], 1)
        w = 2 * np.pi * f_hz
        G = H * np.exp(-1j * w * self.delay_s)
        fc = self.filter_hz[0]
        F = one if fc is None else 1.0 / (1.0 + 1j * f_hz / fc)
        if self.continuous:
            return PlantResponse(f_hz, G[:, None], F[:, None], G, (F * G)[:, None], 1)
        wT = w * self.Ts
        zoh = np.where(wT > 0, (1 - np.exp(-1j * wT)) / (1j * np.where(wT > 0, wT, 1.0)), 1.0)
        return PlantResponse(f_hz, G[:, None], F[:, None], G * zoh, (F * G * zoh)[:, None], 1)


def estimated_integrators(f_hz: np.ndarray, H: np.ndarray) -> int:
    """Integrators of a measured plant from its lowest half decade: ``-slope/20 dB`` per decade, if near a whole number."""
    lf = np.log10(f_hz)
    sel = lf <= lf[0] + 0.5
    if sel.sum() < 3:
        sel = np.arange(f_hz.size) < 3
    slope = np.polyfit(lf[sel], 20 * np.log10(np.abs(H[sel])), 1)[0]
    m = -slope / 20.0
    k = int(round(m))
    return k if 0 <= k <= 3 and abs(m - k) < 0.25 else 0


def nyquist_count(f_hz: np.ndarray, loop: np.ndarray, unstable: int, integrators: int) -> tuple[int, float]:
    """Closed-loop poles outside the stability boundary by the Nyquist criterion (see the module docstring).

    Parameters
    ----------
    f_hz : numpy.ndarray
        Increasing frequencies of the measured band, Hz.
    loop : numpy.ndarray
        ``L`` there, negative-feedback form (``1 + L`` is the return difference).
    unstable : int
        Open-loop poles outside the unit circle (right half plane), plant and controller.
    integrators : int
        Open-loop poles at ``z = 1`` (``s = 0``), plant and controller.

    Returns
    -------
    count : int
        ``Z = P - Delta/(2 pi)``, rounded.
    residue : float
        How far ``Delta/(2 pi)`` is from a whole number (a large one: the band misses a turn).
    """
    ph = np.unwrap(np.angle(1.0 + loop))
    delta = 2.0 * (ph[-1] - ph[0]) - integrators * np.pi
    turns = delta / (2 * np.pi)
    z = unstable - turns
    return int(round(z)), float(abs(z - round(z)))


__all__ = ["END_LOOP_GAIN", "MeasuredPlant", "estimated_integrators", "nyquist_count"]
