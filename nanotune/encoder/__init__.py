"""Incremental-encoder (or interferometer) quadrature signals: Heydemann fit, correction, periodic error."""
