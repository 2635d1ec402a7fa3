"""Hydra entry points, the reality loop, metrics, run outputs and benchmarks."""
