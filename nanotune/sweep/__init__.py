"""Batch sweeps over configs: jobs from a sweep file, a local process pool or a Dask cluster, resume, thresholds."""
