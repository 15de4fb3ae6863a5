"""h2r-bench: the benchmark for Human2Robot video generation.

The package is built in layers, lowest first: errors/logs -> text, checks, protocol, video -> atomic, safejson
-> calibration, results -> dataset -> splits -> predictions, models, convert -> metrics, envs -> scoring, report,
policy -> baselines, study -> evaluate -> leaderboard -> runner -> cli. Every import points down and nothing
imports in a circle; docs/architecture.md has the exact order and tests/test_architecture.py checks it.
"""

from h2r_bench.protocol import PROTOCOL, ClipSpec
from h2r_bench.registration import register_on_import

__version__ = "0.1.0"
__all__ = ["PROTOCOL", "ClipSpec", "__version__"]

register_on_import()  # Gymnasium ids (H2R-Kitchen-v0): registered when gymnasium is imported
