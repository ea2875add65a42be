"""Closed-loop experiments: episodes, executors, statistics, run folders, sweeps, plots."""
