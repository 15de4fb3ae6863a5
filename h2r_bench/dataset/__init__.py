"""The LeRobot dataset layer: `PairedClip` in memory, a writer, a loader, the on-disk layout and the output guard
(``outputs``: how every writer refuses or replaces an output folder).

Importing it changes no environment variable or library setting: splits are read from their local root (lerobot
reads a present root without the Hub), and the writer quiets the encoder and HF datasets only while it writes
(``h2r_bench.logs.writers_kept_quiet``). Going offline is the user's choice (``HF_HUB_OFFLINE=1``).
"""

import h2r_bench.video  # noqa: F401  (sets FFmpeg's log level for lerobot's encoder too)

from h2r_bench.dataset.record import PairedClip, check_clip_id

__all__ = ["PairedClip", "check_clip_id"]
