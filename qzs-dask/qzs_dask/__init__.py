"""Runs qzs FMU experiments on a Dask cluster.

The ``qzs`` binary starts ``python -m qzs_dask`` and talks to it over the line protocol of
docs/dask.md: JSON lines on stdin (the run's settings, then one experiment per line) and on
stdout (one result per experiment, as it arrives). Workers run each experiment with fmpy.
"""

PROTOCOL = 1
