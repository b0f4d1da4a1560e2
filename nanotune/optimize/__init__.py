"""Tuning: any controller's ``{value, vary}`` parameters (or the LQG+I weights of Table I) on a model or on measured FRFs.

The cost (:mod:`.cost`: the five-term DEB cost of Pechgraber et al. Table I, a crossover term, the
flatness and repetitive-filter costs of Eielsen et al.), the constraints (:mod:`.constraints`:
margins, robustness over drawn plants, measured FRFs, crossover, notch depth, a hard rms), their exact
gradients (:mod:`.gradient`), the model-free tuning on a measured plant (:mod:`.measured`), and the
multi-start solver (:mod:`.solver`: SLSQP then trust-constr, on a process pool or a Dask cluster).
"""
