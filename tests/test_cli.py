import json
import re
from pathlib import Path

import numpy as np
import pytest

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
    assert "copy-human" in out and re.search(r"first-frame +hi2r ", out) and "[oracle]" in out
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


def test_build_sim_never_writes_over_a_shipped_split_and_says_whether_it_has_its_bytes(capsys, monkeypatch):
    """The board's sim splits ship with h2r-bench (h2r_bench/splits.py says why): rendering one needs --out, and a
    full rendering says whether it came out with the shipped bytes (it does on the machine that made them)."""
    from types import SimpleNamespace

    import h2r_bench.splits
    from h2r_bench.cli.data import shipped_comparison

    assert main(["data", "build-sim", "--split", "sim-h2r/test"]) == 2
    assert "sim-h2r/test ships with h2r-bench" in capsys.readouterr().err
    shipped = h2r_bench.splits.resolve_split("sim-h2r/tiny")
    assert shipped_comparison("sim-h2r/tiny", shipped.root).startswith("the same bytes as the shipped sim-h2r/tiny")
    other = SimpleNamespace(manifest_hash="sha256:" + "0" * 64)
    monkeypatch.setattr(h2r_bench.splits, "resolve_split", lambda x: shipped if x == "sim-h2r/tiny" else other)
    assert "not the shipped sim-h2r/tiny's bytes" in shipped_comparison("sim-h2r/tiny", Path("elsewhere"))


def _one_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if not line.startswith(("usage:", " "))]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(("argv", "typo", "meant"), [
    (["run", "--model", "copy-human", "--limt", "1"], "--limt", "--limit"),
    (["eval", "--pred", "p", "--split", "sim-h2r/tiny", "--no-porgress"], "--no-porgress", "--no-progress"),
    (["data", "info", "sim-h2r/tiny", "--verfy"], "--verfy", "--verify"),
    (["data", "clips", "sim-h2r/tiny", "--jsn"], "--jsn", "--json"),
    (["leaderboard", "build", "--chek"], "--chek", "--check"),
    (["leaderboard", "verify", "--pred", "p", "s.json", "--nmae", "x"], "--nmae", "--name"),
    (["study", "make", "--runs", "r", "--kind", "success", "--out", "o", "--lmit", "2"], "--lmit", "--limit"),
    (["execute", "--pred", "p", "--split", "sim-h2r/tiny", "--estimater", "e"], "--estimater", "--estimator"),
    (["run", "--modle", "copy-human"], "--modle", "--model"),  # a required option mistyped
])
def test_mistyped_option_suggests_the_near_one_for_every_verb(capsys, argv, typo, meant):
    """issue 22: the verb's own usage and the nearest option, not the top-level usage."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f"usage: h2r-bench {argv[0]}" in err and f"h2r-bench {argv[0]}" in _one_line(err)
    assert f"{typo}: did you mean {meant}?" in err, err


def test_mistyped_verb_suggests_the_near_one(capsys):
    with pytest.raises(SystemExit):
        main(["leaderboard", "bild"])
    assert "did you mean build?" in capsys.readouterr().err


def _parsers(parser):
    import argparse

    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def test_help_texts_are_plain_text():
    """issue 22: no reST double backticks or literal-block colons, and a continued example stays on its lines."""
    from h2r_bench.cli.main import build_parser

    parsers = list(_parsers(build_parser()))
    assert len(parsers) > 20
    for parser in parsers:
        text = parser.format_help()
        assert "``" not in text and "::\n" not in text, parser.prog
    help_text = next(p for p in parsers if p.prog == "h2r-bench leaderboard").format_help()
    verify_line = next(line for line in help_text.splitlines() if "leaderboard verify --pred" in line)
    assert verify_line.rstrip().endswith("\\") and "submission.json --out" not in verify_line


def test_models_lists_each_options_type_and_shared_options_once(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert out.count("--model-arg concurrency=") == 1 and out.count("--model-arg hands=") == 1
    assert "the options of edit-api" in out and "the options of masquerade" in out
    assert "--model-arg steps=...  an integer >= 1:" in out and "--model-arg alter=...  one of none, reversed" in out


def test_intervals_print_at_their_metrics_precision():
    """issue 22: an FVD interval of [0, 2.554e-12] prints as [0.0, 0.0] everywhere a summary prints one."""
    from h2r_bench.cli.execute import summary_line
    from h2r_bench.cli.run import summary
    from h2r_bench.cli.study import summary as study_summary

    result = {"model": {"name": "m"}, "split": "s/t", "mode": "h2r", "num_clips": 2, "manifest_hash": "sha256:" + "0" * 64,
              "aggregates": {"fvd": {"value": 1.2e-12, "ci95": [0.0, 2.554e-12], "n": 2, "note": "standard FVD"},
                             "ssim": {"value": 0.99999, "ci95": [0.9999912, 1.0], "n": 2}}}
    text = summary(result)
    assert "[0.0, 0.0]" in text and "[1.000, 1.000]" in text and "e-12" not in text
    line = summary_line({"split": "s/t", "exec_sr": {"value": 100 / 3, "ci95": [0.0, 66.66666], "n": 3},
                         "exec_progress": {"value": 50.04, "ci95": [10.0, 90.0], "n": 3},
                         "per_task_sr": {"grab_cup": 100.0}, "pose_error_m": 0.01})
    assert "33.3  95% CI [0.0, 66.7]" in line and "exec progress 50.0 [10.0, 90.0]" in line
    scored = {"study": {"study": "x", "kind": "success", "raters": ["a"], "num_items": 3,
                        "agreement_reason": "one rater"},
              "methods": {"m": {"sr": {"value": 100 / 3, "ci95": [1e-9, 66.666], "n": 3}}}}
    assert "33.3  95% CI [0.0, 66.7]" in study_summary(scored)


def test_build_hint_of_h2r_test_names_the_folder_above_the_split():
    from h2r_bench.splits import SPLITS

    command = SPLITS["h2r/test"].build_command()
    assert "/.." not in command and command.endswith("--out " + str(SPLITS["h2r/test"].default_root().parent))


def test_a_run_whose_videos_show_no_robot_says_so():
    """issue 28/30: the tiny Mitty's summary printed embodiment 79.8 and nothing said that no gripper was found in
    41 of 41 frames; a run without a robot in most frames now gets one line that says so."""
    from h2r_bench.cli.run import summary

    def result(frames):
        return {"model": {"name": "m"}, "split": "s/t", "mode": "h2r", "num_clips": 2,
                "manifest_hash": "sha256:" + "0" * 64,
                "aggregates": {"no_robot_frames": {"value": float(np.mean(frames)), "ci95": [0.0, 41.0], "n": 2},
                               "embodiment": {"value": 79.8, "ci95": [70.0, 85.0], "n": 2}},
                "per_clip": [{"clip_id": f"c{i}", "no_robot_frames": float(f)} for i, f in enumerate(frames)]}

    text = summary(result([41, 41]))
    assert "NO ROBOT: the pose estimator finds no gripper in 41.0 of 41 frames" in text and "2 of 2 clips" in text
    assert "COUNTED: 0 of 2 clips counted (2: no robot) by the board's ranking rule" in text
    assert "NO ROBOT" not in summary(result([0, 3])) and "COUNTED" not in summary(result([0, 3]))
    assert "COUNTED: 1 of 2 clips counted (1: no robot) by the board's ranking rule" in summary(result([0, 30]))


def test_execute_has_no_progress_and_limit(capsys):
    """issue 30: `execute` had no --no-progress (every other long verb has)."""
    from h2r_bench.cli.main import main as cli

    with pytest.raises(SystemExit):
        cli(["execute", "--help"])
    out = capsys.readouterr().out
    assert "--no-progress" in out and "--limit" in out
