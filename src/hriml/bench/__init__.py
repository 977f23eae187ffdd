"""Benchmarks and table regenerators: one entry, ``hriml-bench <what>``."""
