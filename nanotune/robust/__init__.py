"""Robustness: the nominal controller on drawn plants (:mod:`.montecarlo`)."""
