"""Sweeps of many runs: jobs, executors, tables."""
