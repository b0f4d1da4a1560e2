"""Time-domain runs of the sampled loop: steps and noise, checking the dynamic error budget."""
