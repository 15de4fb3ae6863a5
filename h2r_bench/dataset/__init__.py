"""The LeRobot dataset layer: `PairedClip` in memory, a writer, a loader, the on-disk layout and the output guard
(``outputs``: how every writer refuses or replaces an output folder).

Importing it sets ``HF_HUB_OFFLINE=1`` unless set (splits are always local) and quiets the
encoder's and HF datasets' console chatter.
"""

import os
import warnings

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1: errors only
os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")
warnings.filterwarnings("ignore", message="Cannot enable progress bars")  # lerobot re-enables them per call

import h2r_bench.video  # noqa: E402,F401  (sets FFmpeg's log level for lerobot's encoder too)

from h2r_bench.dataset.record import PairedClip, check_clip_id  # noqa: E402

__all__ = ["PairedClip", "check_clip_id"]
