"""simdat dataset: build a regenerable benchmark suite on Dask and verify it by regenerating."""
