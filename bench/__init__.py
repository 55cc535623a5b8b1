"""The benchmarks (bench/README.md); ``python -m bench.run`` from the repository root."""
