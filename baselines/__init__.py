"""Baseline model adapters (installed as ``h2r_bench.baselines``): trivial floors first."""
