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
import re
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_verbose = False
_silenced = 0  # how many ffmpeg_silenced blocks are open (decoder threads of the evaluator overlap)
_silence_lock = threading.Lock()
_libav_level = logging.NOTSET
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


@contextmanager
def ffmpeg_silenced() -> Iterator[None]:
    """``with ffmpeg_silenced():`` FFmpeg's log lines (``libav.*`` loggers) dropped while a file is probed or decoded.

    The ``VideoError`` raised for a broken file already quotes FFmpeg's last error ("moov atom not found"), so the
    raw line printed above it is noise. Blocks may overlap across threads: the level is restored when the last one
    closes. With ``-v`` nothing is dropped.
    """
    global _silenced, _libav_level
    if _verbose:
        yield
        return
    logger = logging.getLogger("libav")
    with _silence_lock:
        if _silenced == 0:
            _libav_level = logger.level
            logger.setLevel(logging.CRITICAL + 1)
        _silenced += 1
    try:
        yield
    finally:
        with _silence_lock:
            _silenced -= 1
            if _silenced == 0:
                logger.setLevel(_libav_level)


@contextmanager
def native_stderr_filtered(drop: re.Pattern[str]) -> Iterator[None]:
    """``with native_stderr_filtered(NOISE):`` what native code writes to file descriptor 2 (C++ logging that no
    Python setting reaches: mediapipe's absl and TFLite lines) is held back, and at the end every line but those
    ``drop`` matches is written to stderr. Python's own writes in the block are held back and kept too."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            text = held.read().decode("utf-8", errors="replace")
            kept = "".join(line for line in text.splitlines(keepends=True) if not drop.search(line))
            if kept:
                sys.stderr.write(kept)
                sys.stderr.flush()
