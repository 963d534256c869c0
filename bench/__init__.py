"""Accuracy and speed benchmarks (`make bench`); results go to docs/benchmarks.md."""
