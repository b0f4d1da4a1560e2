"""Parallel execution: the local process pool (:mod:`.pool`) and a Dask cluster (:mod:`.cluster`)."""
