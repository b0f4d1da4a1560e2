"""Noise sources: the one place that owns PSD conventions.

All PSDs are **one-sided**, in the unit of the source squared per Hz:
``current_sensor`` A^2/Hz, ``position_sensor`` and ``output_disturbance``
m^2/Hz, ``input_voltage`` V^2/Hz. The rms over ``[f1, f2]`` is
``sqrt(int PSD df)`` (paper eq. 27).
"""

from nanotune.noise.psd import PsdModel, aliasing_factor, quantisation_psd

__all__ = ["PsdModel", "aliasing_factor", "quantisation_psd"]
