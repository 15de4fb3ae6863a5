"""The one guard of every writer's output folder, and the swap that puts a finished folder in place.

Every verb that writes a folder (``data convert``, ``data build-sim``, ``data merge``, ``synth``,
``study make``) asks :func:`check_out` first, before any work:

* an output that is, or holds, one of the inputs is refused (writing there would replace the sources);
* an existing, non-empty folder is refused without ``overwrite``;
* with ``overwrite``, only a folder of the writer's own kind (:data:`SPLIT`, :data:`QC`) is replaced,
  never a folder a person made; a kind without ``replaceable`` (:data:`STUDY`) is never replaced; a kind
  that knows every file it writes (``written``, e.g. a clips export) refuses a folder holding anything else
  (a file the user added there would be deleted).

:func:`staged` builds the output under ``.<name>.tmp-<pid>`` beside it (swept by
``atomic.clean_stale`` when the writer is killed) and swaps it into place only when complete.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from h2r_bench.dataset.layout import INFO_PATH, is_split_root
from h2r_bench.errors import DatasetError


@dataclass(frozen=True)
class Kind:
    what: str  # "an h2r-bench split"
    owns: Callable[[Path], bool]  # is this folder one the writer made (so --overwrite may replace it)?
    mark: str  # what ``owns`` looks for, for the message
    replaceable: bool = True
    written: Callable[[Path], set[str]] | None = None  # the relative paths the writer made in a folder of its kind


def strangers(root: Path, written: set[str], limit: int = 5) -> list[str]:
    """Up to ``limit`` relative paths under ``root`` that are not in ``written`` nor a folder leading to one."""
    folders = {str(q) for p in written for q in Path(p).parents}
    found: list[str] = []
    for path in sorted(root.rglob("*")):
        rel = str(path.relative_to(root))
        if (path.is_dir() and not path.is_symlink() and rel in folders) or (rel in written and path.is_file()
                                                                             and not path.is_symlink()):
            continue
        found.append(rel + ("/" if path.is_dir() else ""))
        if len(found) >= limit:
            break
    return found


def _is_split(path: Path) -> bool:
    return is_split_root(path)


def _is_qc(path: Path) -> bool:
    import json

    try:
        return json.loads((path / "review.json").read_text()).get("format") == "h2r-bench.synth-review"
    except (OSError, ValueError, AttributeError):
        return False


SPLIT = Kind("an h2r-bench split", _is_split, f"no {INFO_PATH}")
QC = Kind("a synth QC folder", _is_qc, "no review.json of `h2r-bench synth`")
STUDY = Kind("a study folder", lambda p: (p / "key.json").is_file(), "key.json", replaceable=False)


def _empty_dir(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def check_out(root: str | Path, *, overwrite: bool = False, inputs: Iterable[str | Path | None] = (),
              kind: Kind = SPLIT, name: str = "--out") -> Path:
    """Refuse an output folder that would lose something (see the module docstring); return it."""
    root = Path(root)
    resolved = root.resolve()
    for source in inputs:
        if source is None:
            continue
        src = Path(source).resolve()
        if src == resolved or resolved in src.parents:
            raise DatasetError(f"{name} {root}: holds an input ({source}); writing there would replace the sources; "
                               f"choose another {name}")
    if not root.exists() and not root.is_symlink() or _empty_dir(root):
        return root
    if not kind.replaceable:
        raise DatasetError(f"{name} {root}: a folder is already there ({kind.what} is never replaced); choose a new "
                           "folder")
    if not overwrite:
        raise DatasetError(f"{root}: already exists; choose another {name} or pass --overwrite to replace it")
    if root.is_symlink() or not root.is_dir() or not kind.owns(root):
        raise DatasetError(f"{root}: is not {kind.what} ({kind.mark}); --overwrite only replaces {kind.what}, never "
                           f"another folder; choose another {name}")
    foreign = strangers(root, kind.written(root)) if kind.written else []
    if foreign:
        raise DatasetError(f"{root}: holds files {kind.what} did not write ({', '.join(foreign)}); --overwrite would "
                           f"delete them: move them out, or choose another {name}")
    return root


def swap_into_place(tmp_root: Path, root: Path) -> None:
    """Rename the finished ``tmp_root`` to ``root``; an old ``root`` is moved aside first and removed last."""
    if not root.exists():
        os.replace(tmp_root, root)
        return
    backup = root.with_name(f".{root.name}.old-{os.getpid()}")
    os.replace(root, backup)
    try:
        os.replace(tmp_root, root)
    except OSError:
        os.replace(backup, root)
        raise
    shutil.rmtree(backup, ignore_errors=True)


@contextmanager
def staged(root: str | Path) -> Iterator[Path]:
    """``with staged(out) as tmp:`` write into ``tmp``; it replaces ``out`` when the block succeeds, else goes."""
    from h2r_bench.atomic import clean_stale

    root = Path(root)
    root.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(root.parent)
    tmp = root.with_name(f".{root.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        swap_into_place(tmp, root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
