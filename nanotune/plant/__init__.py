"""Plant models: the physical amplifier + VCA + mechanics model and generic LTI plants."""

from nanotune.plant.statespace import StateSpace, freqresp, steady_state
from nanotune.plant.vca import VcaParameters, vca_stage

__all__ = ["StateSpace", "VcaParameters", "freqresp", "steady_state", "vca_stage"]
