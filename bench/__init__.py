"""Benchmarks (not timed tests). Run one with `python -m bench.<module>`; `python -m bench` runs all."""
