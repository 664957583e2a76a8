"""Benchmarks and studies (run as ``python -m benchmarks.NAME``; each has ``--quick``)."""
