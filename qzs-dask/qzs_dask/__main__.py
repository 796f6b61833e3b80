"""``python -m qzs_dask``: the client of the line protocol (see :mod:`qzs_dask.client`)."""

from qzs_dask.client import main

raise SystemExit(main())
