"""Pieces every group stands on: time series as columns, the Dask cluster tasks run on."""
