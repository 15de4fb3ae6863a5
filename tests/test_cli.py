import json
import re

import numpy as np

from h2r_bench.cli.main import main
from h2r_bench.predictions import write_prediction


def test_help_lists_every_verb(capsys):
    try:
        main(["--help"])
    except SystemExit:
        pass
    out = capsys.readouterr().out
    for verb in ("splits", "models", "data", "run", "eval", "leaderboard"):
        assert verb in out


def test_splits_models_and_info(capsys):
    assert main(["splits"]) == 0
    assert "sim-h2r/tiny" in capsys.readouterr().out
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "copy-human" in out and re.search(r"first-frame +hi2r ", out) and "[oracle]" in out  # column width: longest name
    assert main(["data", "info", "sim-epic/tiny", "--verify", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["clips"] == 4 and info["verified"] and len(info["tasks"]) == 4


def test_eval_rejects_mismatched_predictions(tmp_path, capsys):
    write_prediction(tmp_path / "pred", "not-a-clip", np.zeros((41, 224, 416, 3), np.uint8))
    assert main(["eval", "--pred", str(tmp_path / "pred"), "--split", "sim-h2r/tiny"]) == 2
    err = capsys.readouterr().err
    assert "4 missing: sim-h2r-tiny-000000" in err and "not in the split: not-a-clip.mp4" in err
    assert not (tmp_path / "metrics.json").exists()


def test_bad_split_and_model_names(capsys):
    assert main(["data", "info", "sim-h2r/tinny"]) == 2
    assert "Did you mean sim-h2r/tiny" in capsys.readouterr().err
    assert main(["run", "--model", "ground-truht"]) == 2
    assert "Did you mean ground-truth" in capsys.readouterr().err


def test_build_sim_writes_a_split(tmp_path, capsys):
    from h2r_bench.dataset import layout

    out = tmp_path / "unseen"
    assert main(["data", "build-sim", "--split", "sim-epic/unseen", "--num-clips", "1", "--out", str(out)]) == 0
    assert "wrote 1 clips" in capsys.readouterr().out
    (row,) = layout.load_clips(out)
    assert row["meta"]["seen"] is False and row["meta"]["success"] is True
    assert main(["data", "build-sim", "--split", "sim-epic/unseen", "--num-clips", "1", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["data", "build-sim", "--split", "h2r/test"]) == 2
