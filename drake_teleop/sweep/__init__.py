"""Studies at scale: a sweep spec, its trials on a Dask cluster, and its results."""
