"""Task/split registry: which splits exist, where their data is expected, how to build them.

A split is named ``<task>/<split>`` (``h2r/test``, ``sim-epic/unseen``). Its data lives at
``$H2R_BENCH_DATA/<task>/<split>`` (default ``~/.cache/h2r-bench/data``; ``$H2R_BENCH_CACHE`` moves
the whole ``~/.cache/h2r-bench``), except the simulated splits the board ranks (``SHIPPED``: the tiny
and the test splits), which ship inside the package: their bytes are the benchmark. Every present split carries a
manifest (clip ids + sha256 of every video) whose hash names the exact version evaluated.

Why the sim test splits ship instead of being rendered on each machine: a rendering is deterministic on one machine
but not guaranteed elsewhere (on a new machine sim-epic/seen and unseen came out bit for bit, sim-h2r/test and
sim-h2r/tiny did not, the latter from the very commit that shipped it: an object 1.9 cm elsewhere by the end of one
clip of four; README, "Tasks and splits"), and a split built elsewhere may be another split version, one the board
does not know.
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from h2r_bench.dataset import layout
from h2r_bench.dataset.layout import is_split_root  # the dataset layer's predicate, also this module's API
from h2r_bench.errors import DatasetError, SplitNotFoundError

PACKAGE_DATA = Path(__file__).resolve().parent / "data"  # absolute: a split's root works from any folder
# the splits in PACKAGE_DATA: the board's simulated splits, rendered once (see the module docstring)
SHIPPED = frozenset({"sim-h2r/tiny", "sim-h2r/test", "sim-epic/tiny", "sim-epic/seen", "sim-epic/unseen"})

TASKS: dict[str, str] = {
    "h2r": "Human2Robot: real paired human/robot recordings (H&R), fixed camera",
    "epic": "EPIC-Kitchens with synthesized robot arms, egocentric camera; test split by kitchen",
    "sim-h2r": "simulated twin of h2r rendered with robosuite (fixed camera), exact ground truth",
    "sim-epic": "simulated twin of epic rendered with robosuite (moving egocentric camera)",
}


def cache_home() -> Path:
    """Root of everything h2r-bench keeps locally: ``$H2R_BENCH_CACHE`` or ``~/.cache/h2r-bench``."""
    return Path(os.environ.get("H2R_BENCH_CACHE") or Path.home() / ".cache" / "h2r-bench").expanduser()


def data_home() -> Path:
    """Root of locally built splits: ``$H2R_BENCH_DATA`` or ``<cache home>/data``."""
    return Path(os.environ.get("H2R_BENCH_DATA") or cache_home() / "data").expanduser()


@dataclass(frozen=True)
class SplitSpec:
    task: str
    split: str
    description: str
    expected_clips: int | None
    build: str  # the command that builds it; {root} is replaced by the expected path
    simulated: bool = False  # rendered by h2r_bench.envs: H2R-Kitchen-v0 can execute its clips

    @property
    def name(self) -> str:
        return f"{self.task}/{self.split}"

    @property
    def shipped(self) -> bool:
        return self.name in SHIPPED

    def default_root(self) -> Path:
        base = PACKAGE_DATA if self.shipped else data_home()
        return base / self.task / self.split

    def build_command(self) -> str:
        """The command that builds this split; ``{root}`` is its expected folder, ``{parent}`` the folder above."""
        root = self.default_root()
        return self.build.format(root=root, parent=root.parent)


_H2R_CONVERT = "h2r-bench data convert h2r --src /path/to/H2R/data/v1 --out {parent}"  # writes {parent}/train, /test
_EPIC_CONVERT = (
    "h2r-bench data convert folders --human HUMAN_DIR --robot ROBOT_DIR --out {root} "
    "(the folder-pair output of the robot-synthesis pipeline, one folder per split)"
)
_SIM = "h2r-bench data build-sim --split {name} --out {{root}}"


# The simulator declares its splits (sizes, descriptions, recipes); named by a string entry point, as the model
# registry names its adapters, because envs/ sits above this registry (docs/architecture.md, "Entry points").
SIM_SPLITS_ENTRY = "h2r_bench.envs.splits:SIM_SPLITS"


def _sim_specs() -> list[SplitSpec]:
    """The simulated splits, as `h2r_bench.envs` defines them (sizes, descriptions)."""
    import importlib

    module, attr = SIM_SPLITS_ENTRY.split(":")
    sims = getattr(importlib.import_module(module), attr)
    return [SplitSpec(*name.split("/"), s.description, s.num_clips, _SIM.format(name=name), simulated=True)
            for name, s in sims.items()]


SPLITS: dict[str, SplitSpec] = {
    s.name: s
    for s in (
        SplitSpec("h2r", "train", "H&R paired clips for training (all that remain after test)", 11288, _H2R_CONVERT),
        SplitSpec("h2r", "test", "500 H&R clips held out for test (episodes chosen by seed)", 500, _H2R_CONVERT),
        SplitSpec("epic", "train", "EPIC-Kitchens synthesized pairs for training", 34620, _EPIC_CONVERT),
        SplitSpec("epic", "seen", "100 test clips from kitchens present in train", 100, _EPIC_CONVERT),
        SplitSpec("epic", "unseen", "100 test clips from kitchens absent from train", 100, _EPIC_CONVERT),
        *_sim_specs(),
    )
}

DEFAULT_SPLIT = "sim-h2r/tiny"


def split_spec(name: str) -> SplitSpec:
    """The registered split ``name``; an unknown name suggests near matches."""
    if name in SPLITS:
        return SPLITS[name]
    near = difflib.get_close_matches(name, list(SPLITS), n=3)
    hint = f" Did you mean {', '.join(near)}?" if near else ""
    raise SplitNotFoundError(f"unknown split {name!r}.{hint} `h2r-bench splits` lists them all.")


@dataclass
class LocalSplit:
    """A split whose data is on disk: its root, manifest and manifest hash."""

    name: str
    root: Path

    @cached_property
    def manifest(self) -> dict[str, Any]:
        return layout.load_manifest(self.root)

    @property
    def manifest_hash(self) -> str:
        return self.manifest["manifest_hash"]

    @property
    def repo_id(self) -> str:
        """The LeRobot repo id the split was written with: ``LeRobotDataset(split.repo_id, root=split.root)``."""
        return layout.load_info(self.root).repo_id

    @property
    def clip_ids(self) -> list[str]:
        return [c["clip_id"] for c in self.manifest["clips"]]

    @property
    def human_only(self) -> bool:
        """A split of human videos without robot videos (``data convert epic``; ``synth`` adds the robots)."""
        return layout.ROBOT_KEY not in layout.load_info(self.root).features

    def require_robot(self, what: str) -> None:
        if self.human_only:
            raise DatasetError(f"split {self.name} ({self.root}) is human-only: it has no robot videos to {what}. "
                               f"Add robots with `h2r-bench synth --split {self.root} --out ROOT`.")

    def verify(self) -> None:
        """Raise `ManifestMismatchError` if any video file differs from the manifest's sha256."""
        from h2r_bench.errors import ManifestMismatchError

        problems = layout.verify_files(self.root, self.manifest)
        if problems:
            raise ManifestMismatchError(f"{self.root}: data does not match its manifest:\n  " + "\n  ".join(problems))


def resolve_split(name_or_path: str | Path) -> LocalSplit:
    """A registered split name or the root of a dataset written by h2r-bench, as a `LocalSplit`."""
    path = Path(name_or_path).expanduser()
    if is_split_root(path):
        return LocalSplit(layout.load_info(path).split, path)
    if str(name_or_path) not in SPLITS and path.exists():
        raise DatasetError(f"{path}: not an h2r-bench split (no {layout.INFO_PATH}); write one with `h2r-bench data ...`")
    text = str(name_or_path)
    if text not in SPLITS and (path.is_absolute() or text.startswith((".", "~")) or text.count("/") > 1):
        raise DatasetError(f"{path}: no such folder (neither a split root nor a registered split name; "
                           "`h2r-bench splits` lists the names)")
    spec = split_spec(str(name_or_path))
    root = spec.default_root()
    if not is_split_root(root):
        raise SplitNotFoundError(f"split {spec.name} is not present: expected at {root}. Build it with:\n  {spec.build_command()}")
    return LocalSplit(spec.name, root)


def split_status() -> list[dict[str, Any]]:
    """One row per registered split: name, expected clips, present, clips on disk, path."""
    rows = []
    for spec in SPLITS.values():
        root = spec.default_root()
        present = is_split_root(root)
        clips, human_only = None, None
        if present:
            try:
                info = layout.load_info(root)
                clips, human_only = info.num_clips, layout.ROBOT_KEY not in info.features
            except DatasetError:
                present = False
        rows.append(
            {"split": spec.name, "expected_clips": spec.expected_clips, "present": present, "clips": clips,
             "human_only": human_only, "root": str(root), "description": spec.description}
        )
    return rows
