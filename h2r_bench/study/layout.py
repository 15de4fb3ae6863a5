"""A study folder on disk, and the kinds of study (what raters are asked, which answers are allowed).

    DIR/
    ├── key.json            PRIVATE: item -> clip id and method (which method made which video)
    ├── scores.json         written by `study score` (format h2r-bench.human-scores, see scores.py)
    └── page/               publish this folder: nothing in it tells which method made which video
        ├── index.html      self-contained page (the study is inlined; no network)
        ├── study.json      {"format", "study", "kind", "question", "choices", "items": [...]}
        └── v/<random>.mp4  re-encoded videos (no metadata but the encoder's), <random>.png references
"""

from __future__ import annotations

from dataclasses import dataclass

STUDY_FORMAT = "h2r-bench.study"
KEY_FORMAT = "h2r-bench.study-key"
ANSWERS_FORMAT_FIELDS = ("study", "rater", "answers")
KEY_FILE = "key.json"
PAGE_DIR = "page"
STUDY_FILE = "study.json"
MEDIA_DIR = "v"


@dataclass(frozen=True)
class Kind:
    name: str
    question: str
    choices: tuple[str, ...]  # binary kinds: (positive, negative); preference: candidate ids
    shows_reference: bool = False

    @property
    def binary(self) -> bool:
        return self.name != "preference"


KINDS: dict[str, Kind] = {
    "success": Kind("success", "Does the robot complete the task the human demonstrates? (artifacts, temporal "
                    "jumps, distortions or wrong arm motion count as failure)", ("success", "failure")),
    "preference": Kind("preference", "Which robot video has the highest overall quality?", ()),
    "embodiment": Kind("embodiment", "Does the robot arm in the video look like the reference robot (appearance "
                       "and structure, throughout the clip)?", ("match", "mismatch"), shows_reference=True),
}
