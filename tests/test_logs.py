"""Log lines and FFmpeg's messages stay out of the progress bars (issue 22): other packages' only at -v."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from h2r_bench import logs


@pytest.fixture
def root_logging():
    """The root and h2r_bench loggers restored afterwards; the ``datasets`` logger as it is before HF ``datasets`` is
    imported (importing it sets that logger to WARNING with a handler of its own, so this test's result depended on
    whether an earlier test in the same worker had imported lerobot)."""
    root, hf = logging.getLogger(), logging.getLogger("datasets")
    saved = root.handlers[:], root.level, logging.getLogger("h2r_bench").level
    saved_hf = hf.handlers[:], hf.level
    hf.handlers[:] = []
    hf.setLevel(logging.NOTSET)
    yield
    root.handlers[:] = saved[0]
    root.setLevel(saved[1])
    logging.getLogger("h2r_bench").setLevel(saved[2])
    hf.handlers[:] = saved_hf[0]
    hf.setLevel(saved_hf[1])


def test_other_packages_info_lines_show_only_at_verbose(root_logging, capsys):
    from tqdm import tqdm

    logs.configure(verbose=False)
    assert sum(isinstance(h, logs.TqdmHandler) for h in logging.getLogger().handlers) == 1
    with tqdm(total=2, desc="evaluating") as bar:
        logging.getLogger("datasets").info("JAX version 0.12.1 available.")  # HF datasets, imported by lerobot
        logging.getLogger("lerobot.datasets").warning("a warning of lerobot")
        logging.getLogger("h2r_bench.evaluate").info("FVD 812.40 over 4 clips")
        bar.update(2)
    err = capsys.readouterr().err
    lines = [line.strip() for line in err.replace("\r", "\n").splitlines()]  # a bar redraws itself after \r
    assert "JAX version" not in err
    assert "WARNING a warning of lerobot" in lines and "INFO FVD 812.40 over 4 clips" in lines, err
    logs.configure(verbose=True)
    assert sum(isinstance(h, logs.TqdmHandler) for h in logging.getLogger().handlers) == 1
    logging.getLogger("datasets").info("JAX version 0.12.1 available.")
    assert "INFO datasets: JAX version" in capsys.readouterr().err


def test_ffmpeg_stays_quiet_after_lerobot_gives_it_the_terminal(tmp_path, capfd):
    """lerobot restores FFmpeg's own log callback after each video (its encoder threads too), which printed
    x264's statistics and "moving the moov atom" lines straight into the writer's progress bar."""
    import av.logging

    from h2r_bench.dataset.writer import write_paired_dataset
    from h2r_bench.synthetic import synthetic_clips
    from h2r_bench.video import write_video

    av.logging.restore_default_callback()  # what lerobot leaves behind
    capfd.readouterr()  # what earlier tests left in the worker's descriptors is not this test's
    write_paired_dataset(tmp_path / "s", synthetic_clips(2), "h2r-bench/s", split="s/test", progress=False)
    av.logging.restore_default_callback()
    write_video(tmp_path / "x.mp4", np.zeros((41, 224, 416, 3), np.uint8), fps=8)
    err = capfd.readouterr().err
    # "moving the moov atom" is what the encoder printed; a decoder's "moov atom not found" from an earlier test's
    # corrupt file can reach this test late (PyAV folds repeats and prints the count with the next line)
    assert "[mp4 @" not in err and "[libx264" not in err and "moving the moov atom" not in err, err[:500]


def test_native_stderr_filtered_drops_only_the_matching_lines(capfd):
    """issue 30: what native code writes to fd 2 is held back; the lines that match are dropped, the rest kept in
    order."""
    import os
    import re

    with logs.native_stderr_filtered(re.compile(r"^W0000 ")):
        os.write(2, b"W0000 00:00:1.5 1 feedback.cc:114] noise\nE0000 a real error\nW0000 more noise\nlast\n")
    assert capfd.readouterr().err == "E0000 a real error\nlast\n"
