"""Dynamic error budget: PSD through each error sensitivity, cumulative PSD, rms (eq. 25-27)."""
