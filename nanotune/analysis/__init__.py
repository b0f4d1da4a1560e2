"""Closed-loop analysis of the sampled loop: S, T, error sensitivities, metrics, margins."""
