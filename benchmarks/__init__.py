"""Benchmarks that write their results to files (never timed assertions in tests)."""
