"""``python -m h2r_bench.cli``: the same as ``h2r-bench`` (for ``torchrun -m`` and ``accelerate launch -m``)."""

import sys

from h2r_bench.cli.main import console_main

sys.exit(console_main())
