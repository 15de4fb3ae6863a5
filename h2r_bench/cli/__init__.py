"""The `h2r-bench` command line."""

from h2r_bench.cli.main import main

__all__ = ["main"]
