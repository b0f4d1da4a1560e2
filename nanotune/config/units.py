"""``units``: the position and input units the config's numbers are written in, and how results are shown.

nanotune computes in whatever unit the plant is written in: a plant in rad per V gives errors in
rad, a noise PSD in rad²/Hz. The JSON documents keep their keys (``rms_m``, ``x_rms_max_m``) and hold
the values in that unit; labels, tables, figures and the report name it and show small errors with
the unit's nano prefix (nm for a length, nrad for an angle). The default rms target of the cost, 1 nm,
exists only for a length; a plant in an angle has none unless the config gives one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from nanotune.config.base import PositiveFloat, Spec

#: position units: (quantity, factor to the SI unit of the quantity)
POSITION_UNITS = {"m": ("length", 1.0), "mm": ("length", 1e-3), "um": ("length", 1e-6), "nm": ("length", 1e-9),
                  "rad": ("angle", 1.0), "mrad": ("angle", 1e-3), "urad": ("angle", 1e-6)}
#: how each SI unit is shown: its symbol, and the small unit errors are shown in (symbol, factor)
_SHOWN = {"length": ("m", ("nm", 1e-9)), "angle": ("rad", ("nrad", 1e-9))}
_SYMBOL = {"m": "m", "mm": "mm", "um": "µm", "nm": "nm", "rad": "rad", "mrad": "mrad", "urad": "µrad"}
#: the cost's default rms target and its normalisation, in m (a length only)
DEFAULT_RMS_M = 1e-9


class UnitsSpec(Spec):
    """``units``: what the plant's position and input are measured in (labels and defaults follow)."""

    position: Literal["m", "mm", "um", "nm", "rad", "mrad", "urad"] = Field(
        "m", description="the plant's position unit (its output; noise PSDs in this unit squared per Hz)")
    input: Literal["V", "A", "N"] = Field("V", description="the plant's input unit (the controller's output)")
    range: PositiveFloat | None = Field(
        None, description="the stage's travel, in the position unit: a noise source whose rms error exceeds it "
                          "is flagged as a unit slip")


@dataclass(frozen=True)
class Units:
    """How a config's numbers are shown.

    Attributes
    ----------
    position : str
        The position unit as written in the config (``m``, ``um``, ``rad``, ...).
    input : str
        The input unit (``V``, ``A``, ``N``).
    range : float or None
        The stage's travel, in the position unit.
    """

    position: str = "m"
    input: str = "V"
    range: float | None = None

    @property
    def quantity(self) -> str:
        """``length`` or ``angle``."""
        return POSITION_UNITS[self.position][0]

    @property
    def symbol(self) -> str:
        """The position unit's symbol (``m``, ``µm``, ``rad``)."""
        return _SYMBOL[self.position]

    @property
    def small(self) -> str:
        """The unit small errors are shown in (``nm``, ``nrad``)."""
        return _SHOWN[self.quantity][1][0]

    @property
    def small_scale(self) -> float:
        """Factor from a value in the position unit to :attr:`small`."""
        return POSITION_UNITS[self.position][1] / _SHOWN[self.quantity][1][1]

    @property
    def psd(self) -> str:
        """The unit of a position PSD (``m²/Hz``)."""
        return f"{self.symbol}²/Hz"

    def translate(self, unit: str) -> str:
        """A unit written for metres and volts (``m^2/Hz``, ``m/V``) in this config's units.

        Examples
        --------
        >>> Units("um", "N").translate("m^2/Hz per V")
        'µm^2/Hz per N'
        """
        out = re.sub(r"(?<![A-Za-zµ])m(?![A-Za-z])", self.symbol, unit)
        return re.sub(r"(?<![A-Za-z])V(?![A-Za-z])", self.input, out)

    @property
    def default_rms_limit(self) -> float | None:
        """The cost's default rms target in the position unit: 1 nm for a length, none for an angle."""
        return DEFAULT_RMS_M / POSITION_UNITS[self.position][1] if self.quantity == "length" else None


def units_of(cfg) -> Units:
    """The :class:`Units` of a validated config (metres and volts when it gives none)."""
    u = getattr(cfg, "units", None)
    return Units(u.position, u.input, u.range) if u is not None else Units()


__all__ = ["DEFAULT_RMS_M", "POSITION_UNITS", "Units", "UnitsSpec", "units_of"]
