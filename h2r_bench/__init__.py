"""h2r-bench: the benchmark for Human2Robot video generation."""

from h2r_bench.protocol import PROTOCOL, ClipSpec
from h2r_bench.registration import register_on_import

__version__ = "0.1.0"
__all__ = ["PROTOCOL", "ClipSpec", "__version__"]

register_on_import()  # Gymnasium ids (H2R-Kitchen-v0): registered when gymnasium is imported
