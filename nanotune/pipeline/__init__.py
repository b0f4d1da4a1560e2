"""The pipeline from validated specs to per-controller results (:mod:`.system`) and the figures every path shares."""
