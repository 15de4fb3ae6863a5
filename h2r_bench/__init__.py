"""h2r-bench: the benchmark for Human2Robot video generation."""

from h2r_bench.protocol import PROTOCOL, ClipSpec

__version__ = "0.1.0"
__all__ = ["PROTOCOL", "ClipSpec", "__version__"]
