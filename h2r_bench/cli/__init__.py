"""The `h2r-bench` command line."""

from h2r_bench.cli.main import console_main, main

__all__ = ["console_main", "main"]
