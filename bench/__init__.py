"""Benchmarks: each module runs with one command and records its figures in BENCHMARKS.md."""
