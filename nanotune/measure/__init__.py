"""Measuring a stage: excitation signals (:mod:`.excitation`) and FRFs from recorded time series (:mod:`.estimate`)."""
