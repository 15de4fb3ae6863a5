"""Where log lines go: above the progress bars; h2r-bench's from INFO, other packages' (lerobot, datasets, FFmpeg)
only from WARNING unless ``-v``.

FFmpeg writes to the terminal itself once its default log callback is back (lerobot restores it after each
video it encodes or probes, from its encoder threads too), which lands its lines inside a progress bar.
:func:`quiet_ffmpeg` routes them through Python's logging again, so they pass :class:`TqdmHandler` like every
other line, and :func:`ffmpeg_kept_quiet` keeps them there while lerobot writes. :func:`writers_kept_quiet` adds
what an encoding run needs on top (SVT-AV1's banner, HF datasets' progress bars) for the length of the write only:
importing h2r-bench changes no environment variable and no library setting.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_verbose = False
_QUIET = ("OpenGL", "matplotlib", "PIL")  # their INFO/DEBUG lines are never about the benchmark, even at -v


class TqdmHandler(logging.Handler):
    """Writes each record with ``tqdm.write``: above an active progress bar, never inside it."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def configure(verbose: bool = False) -> None:
    """The CLI's logging: h2r-bench at INFO (DEBUG with ``-v``), everything else at WARNING (DEBUG with ``-v``)."""
    global _verbose
    _verbose = verbose
    handler = TqdmHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s" if verbose else "%(levelname)s %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [h for h in root.handlers if not isinstance(h, TqdmHandler)] + [handler]  # once, whatever runs it
    root.setLevel(logging.DEBUG if verbose else logging.WARNING)
    logging.getLogger("h2r_bench").setLevel(logging.DEBUG if verbose else logging.INFO)
    for name in _QUIET:
        logging.getLogger(name).setLevel(logging.WARNING)
    if "av" in sys.modules:
        quiet_ffmpeg()


def quiet_ffmpeg() -> None:
    """FFmpeg's messages through Python's logging (errors only; from INFO with ``-v``), not straight to the terminal."""
    import av.logging

    av.logging.set_level(av.logging.INFO if _verbose else av.logging.ERROR)


@contextmanager
def ffmpeg_kept_quiet() -> Iterator[None]:
    """``with ffmpeg_kept_quiet():`` lerobot's calls of ``av.logging.restore_default_callback`` keep PyAV's callback."""
    import av.logging

    original = av.logging.restore_default_callback
    av.logging.restore_default_callback = quiet_ffmpeg
    quiet_ffmpeg()
    try:
        yield
    finally:
        av.logging.restore_default_callback = original
        quiet_ffmpeg()


@contextmanager
def writers_kept_quiet() -> Iterator[None]:
    """``with writers_kept_quiet():`` a LeRobot write without SVT-AV1's banner or HF datasets' progress bars.

    For the length of the block only, then restored: ``SVT_LOG=1`` (SVT-AV1 errors only; read when an encoder
    starts) unless the user set it, HF datasets' progress bars off (lerobot turns them back on after each of its
    own reads), and FFmpeg kept quiet (:func:`ffmpeg_kept_quiet`).
    """
    user_svt = os.environ.get("SVT_LOG")
    if user_svt is None:
        os.environ["SVT_LOG"] = "1"
    try:
        with _datasets_bars_hidden(), ffmpeg_kept_quiet():
            yield
    finally:
        if user_svt is None:
            os.environ.pop("SVT_LOG", None)


@contextmanager
def _datasets_bars_hidden() -> Iterator[None]:
    """HF datasets' progress bars hidden whatever lerobot enables meanwhile; the previous state afterwards."""
    import importlib

    try:  # the module itself: ``datasets.utils.tqdm`` as an attribute is its tqdm class
        bars = importlib.import_module("datasets.utils.tqdm")
    except ImportError:
        yield
        return
    check, state = bars.are_progress_bars_disabled, bars._hf_datasets_progress_bars_disabled
    bars.are_progress_bars_disabled = lambda: True  # what datasets' tqdm asks each time it draws a bar
    try:
        yield
    finally:
        bars.are_progress_bars_disabled = check
        bars._hf_datasets_progress_bars_disabled = state
