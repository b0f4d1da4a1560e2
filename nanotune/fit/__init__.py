"""Identification of amplifier and VCA parameters from measured FRFs (Pechgraber et al., Sec. V-A, Fig. 7)."""
