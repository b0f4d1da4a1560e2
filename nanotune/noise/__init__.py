"""Noise sources: the one place that owns PSD conventions.

All PSDs are **one-sided**, in the unit of the source squared per Hz:
the units of each location are in :data:`nanotune.noise.locations.LOCATION_TABLE`. The rms over ``[f1, f2]`` is
``sqrt(int PSD df)`` (paper eq. 27).
"""

from nanotune.noise.locations import LOCATION_TABLE, LOCATIONS, SENSITIVITY_UNITS, UNITS
from nanotune.noise.psd import PsdModel, aliasing_factor, quantisation_psd

__all__ = ["LOCATIONS", "LOCATION_TABLE", "SENSITIVITY_UNITS", "UNITS", "PsdModel", "aliasing_factor",
           "quantisation_psd"]
