"""Tuning of LQG+I weights against the five-term DEB cost (Pechgraber et al., Sec. IV-D, Table I)."""
