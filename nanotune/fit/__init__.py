"""Models from measured FRFs, with standard errors and identifiability.

The grey box of the voice-coil stage (:mod:`.problem`, Pechgraber et al. Sec. V-A: amplifier and VCA
parameters), a modal model of any stage with no start values (:mod:`.modal`: vector fitting, then least
squares, the order chosen by BIC), a rational one (:mod:`.rational`), and what is honest about a fit:
its flags, departures and distortion (:mod:`.selection`), solved by :mod:`.solve`.
"""
