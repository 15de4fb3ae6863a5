"""The split manifests the leaderboard knows: ``leaderboard/manifests/<task>__<split>.json``.

Each file holds ``{"split": "sim-h2r/tiny", "manifest_hash": "sha256:<64 hex>", "clip_ids": [...],
"features": <the reference robot videos' I3D features, see ``features``>}``. A submission is only
accepted when its ``manifest_hash`` is one of these, its split name is the manifest's and its
per-clip ids are exactly the manifest's clip ids; its FVD is recomputed against ``features``.

Which board a command uses (:func:`resolve_board`): ``--board DIR``; else ``./leaderboard`` when the current folder
has one (it holds ``submission.schema.json``); else, for a read-only check (``validate``), the schema and manifests
that ship inside the installed package (``h2r_bench.leaderboard_files``, mapped from the repository's ``leaderboard/``
folder), so it works outside a clone. What writes into a board (``verify``'s record, ``build``'s files,
``add-manifest``) never falls back to the installed copy: without a board it is an error that says what to pass.
``h2r-bench leaderboard init DIR`` (:func:`init_board`) starts a board from the installed schema and manifests.

    leaderboard/
      submission.schema.json
      manifests/sim-h2r__tiny.json      one file per split
      submissions/*.json                one file per (method, split, mode)
      README.md  index.html             built by `h2r-bench leaderboard build`
"""

from __future__ import annotations

import re
from pathlib import Path

import h2r_bench
from h2r_bench import safejson
from h2r_bench.atomic import write_json_atomic
from h2r_bench.errors import ArgumentError, BoardNotFoundError, SubmissionError

MANIFESTS_DIR = "manifests"
SUBMISSIONS_DIR = "submissions"
SCHEMA_FILE = "submission.schema.json"

_HASH = re.compile(r"^sha256:[0-9a-f]{64}$")
_SPLIT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*/[A-Za-z0-9][A-Za-z0-9._-]*$")


BOARD_FOLDER = "leaderboard"  # the board a command finds in the current folder: ./leaderboard


def is_board(folder: str | Path) -> bool:
    """A leaderboard folder: it holds ``submission.schema.json``."""
    return (Path(folder) / SCHEMA_FILE).is_file()


def resolve_board(board: str | Path | None, *, writes: bool, option: str = "--board") -> Path:
    """The board folder a command uses: ``board`` when given (it must hold the schema); else ``./leaderboard`` when
    the current folder has one; else, only when nothing is written (``writes=False``), the installed copy
    (:func:`default_board_dir`). Raises ``BoardNotFoundError`` (what to pass) or ``ArgumentError``."""
    if board is not None:
        board = Path(board).expanduser()
        if not is_board(board):
            what = "does not exist" if not board.exists() else f"holds no {SCHEMA_FILE}"
            raise ArgumentError(f"{option} {board}: {what}; a board folder holds {SCHEMA_FILE} and {MANIFESTS_DIR}/ "
                                f"(a clone's leaderboard/, or one made by `h2r-bench leaderboard init {board}`)")
        return board
    local = Path.cwd() / BOARD_FOLDER
    if is_board(local):
        return Path(BOARD_FOLDER)
    if not writes:
        return default_board_dir()
    raise BoardNotFoundError(
        f"no board folder: {option} was not given and the current folder ({Path.cwd()}) has no "
        f"{BOARD_FOLDER}/{SCHEMA_FILE}. Pass {option} DIR (the board to write into: a clone's leaderboard/, or "
        f"one made by `h2r-bench leaderboard init DIR`), or run from the folder that holds {BOARD_FOLDER}/; "
        "nothing is written into the copy installed with the package")


def init_board(folder: str | Path) -> Path:
    """Start a board at ``folder``: the installed schema, every registered manifest, the maintainers' public key and
    an empty ``submissions/``.

    Refuses a folder that is already a board or holds anything (nothing of yours is overwritten)."""
    import shutil

    folder = Path(folder).expanduser()
    if is_board(folder):
        raise ArgumentError(f"{folder}: is already a board (it holds {SCHEMA_FILE}); use it with --board {folder}")
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise ArgumentError(f"{folder}: exists and is not an empty folder; choose a new folder for the board")
    source = installed_board_dir()
    (folder / MANIFESTS_DIR).mkdir(parents=True, exist_ok=True)
    (folder / SUBMISSIONS_DIR).mkdir(exist_ok=True)
    for path in sorted((source / MANIFESTS_DIR).glob("*.json")):
        shutil.copyfile(path, folder / MANIFESTS_DIR / path.name)
    from h2r_bench.leaderboard.signing import PUBLIC_KEY_FILE

    from h2r_bench.leaderboard.table import AGREEMENT_FILE

    for name in (PUBLIC_KEY_FILE, AGREEMENT_FILE):  # whose signatures make a row verified; how well the rules agree
        if (source / name).is_file():
            shutil.copyfile(source / name, folder / name)
    shutil.copyfile(source / SCHEMA_FILE, folder / SCHEMA_FILE)  # last: a folder with the schema is a board
    return folder


def default_board_dir() -> Path:
    """The board read-only checks fall back to (:func:`resolve_board`): the repository's ``leaderboard/`` in a
    clone; else the copy installed with the package. Nothing writes here unless it is named with ``--board``."""
    repo = Path(h2r_bench.__file__).resolve().parents[1] / "leaderboard"
    if (repo / SCHEMA_FILE).is_file():
        return repo
    return installed_board_dir()


def installed_board_dir() -> Path:
    """The schema and manifests installed with the package (``h2r_bench.leaderboard_files``)."""
    import importlib.util

    spec = importlib.util.find_spec("h2r_bench.leaderboard_files")
    if spec is None or not spec.submodule_search_locations:
        raise SubmissionError("h2r_bench.leaderboard_files", ["the installed package lacks the leaderboard files; "
                                                              "reinstall h2r-bench or pass --board DIR"])
    return Path(list(spec.submodule_search_locations)[0])


def manifest_filename(split: str) -> str:
    """``sim-h2r/tiny`` -> ``sim-h2r__tiny.json``."""
    return split.replace("/", "__") + ".json"


def check_manifest(data: object) -> list[str]:
    """Problems with a manifest record (empty when it is well formed)."""
    if not isinstance(data, dict):
        return ["(top level): a manifest is a JSON object with split, manifest_hash and clip_ids"]
    problems = []
    split, digest, ids = data.get("split"), data.get("manifest_hash"), data.get("clip_ids")
    if not isinstance(split, str) or not _SPLIT.match(split):
        problems.append(f"split: {split!r} is not a split name like 'sim-h2r/tiny'")
    if not isinstance(digest, str) or not _HASH.match(digest):
        problems.append(f"manifest_hash: {digest!r} is not 'sha256:' followed by 64 lowercase hex digits")
    if not isinstance(ids, list) or not ids or not all(isinstance(i, str) and i for i in ids):
        problems.append("clip_ids: must be a non-empty list of non-empty strings")
        return problems
    if data.get("features") is not None:
        from h2r_bench.leaderboard.features import decode_features

        problems += decode_features(data["features"], len(ids), "features")[1]
    elif len(set(ids)) != len(ids):
        seen: set[str] = set()
        dups = sorted({i for i in ids if i in seen or seen.add(i)})
        problems.append(f"clip_ids: duplicate clip ids {dups[:5]}")
    return problems


def known_manifests(board_dir: str | Path | None = None) -> dict[str, dict]:
    """``{manifest_hash: {"split": name, "clip_ids": [...]}}`` read from ``<board_dir>/manifests/*.json``.

    Raises ``SubmissionError`` for a malformed manifest file or two files that disagree on a hash.
    """
    folder = Path(board_dir or resolve_board(None, writes=False)) / MANIFESTS_DIR
    known: dict[str, dict] = {}
    for path in sorted(folder.glob("*.json")):
        try:
            data = safejson.load_path(path)
        except safejson.JSONProblems as err:
            raise SubmissionError(path, err.problems) from None
        problems = check_manifest(data)
        if problems:
            raise SubmissionError(path, problems)
        digest = data["manifest_hash"]
        entry = {"split": data["split"], "clip_ids": list(data["clip_ids"]), "features": data.get("features")}
        if digest in known and known[digest] != entry:
            raise SubmissionError(path, [f"manifest_hash: {digest} is also registered for a different split/clips"])
        known[digest] = entry
    return known


def register_manifest(split: str, manifest_hash: str, clip_ids: list[str], board_dir: str | Path | None = None,
                      features=None) -> Path:
    """Write ``<board_dir>/manifests/<task>__<split>.json`` (atomically) and return its path.

    ``features``: the reference videos' I3D features, (N, 400) in ``clip_ids`` order (or their encoded
    record); without them no FVD on this split can be checked, so no submission on it is accepted.
    """
    from h2r_bench.leaderboard.features import encode_features

    record = {"split": split, "manifest_hash": manifest_hash,
              "clip_ids": list(clip_ids) if isinstance(clip_ids, (list, tuple)) else clip_ids}
    if features is not None:
        record["features"] = features if isinstance(features, dict) else encode_features(features)
    folder = Path(board_dir or resolve_board(None, writes=True)) / MANIFESTS_DIR
    problems = check_manifest(record)
    if problems:
        raise SubmissionError(folder, problems)
    path = folder / manifest_filename(split)
    write_json_atomic(path, record)
    return path


def manifest_record(manifest: dict) -> dict:
    """The board's record (split, manifest_hash, clip_ids) of a manifest in either form.

    Accepts the board's own form, or a dataset's ``h2r_bench/manifest.json`` (``"clips": [{"clip_id"}]``),
    whose hash is recomputed with ``h2r_bench.dataset.layout.manifest_hash`` before it is trusted.
    """
    if isinstance(manifest, dict) and "clips" in manifest and "clip_ids" not in manifest:
        from h2r_bench.dataset.layout import manifest_hash

        try:
            actual = manifest_hash(manifest)
            ids = [c["clip_id"] for c in manifest["clips"]]
        except (KeyError, TypeError, ValueError) as err:
            raise SubmissionError("(manifest)", [f"clips: not a dataset manifest ({err!r})"]) from None
        if manifest.get("manifest_hash") != actual:
            raise SubmissionError("(manifest)", [f"manifest_hash: recorded {manifest.get('manifest_hash')} but the "
                                                 f"contents hash to {actual}; the file was edited"])
        return {"split": manifest.get("split"), "manifest_hash": actual, "clip_ids": ids}
    return manifest


def register_split(name_or_root: str | Path, board_dir: str | Path | None = None) -> Path:
    """Register the manifest of a split present on disk (a registered name or a dataset root)."""
    from h2r_bench.splits import resolve_split

    board_dir = board_dir or resolve_board(None, writes=True)  # before the features are computed
    local = resolve_split(name_or_root)
    record = manifest_record(local.manifest)
    features = reference_features(local, record["clip_ids"])
    return register_manifest(local.name, record["manifest_hash"], record["clip_ids"], board_dir, features=features)


def reference_features(split, clip_ids: list[str], device: str = "cpu"):
    """(N, 400) I3D features of the split's reference robot videos, through the evaluator's feature cache."""
    import numpy as np
    from tqdm import tqdm

    from h2r_bench.dataset.loader import PairedClipDataset
    from h2r_bench.evaluate import default_cache_dir
    from h2r_bench.metrics.feature_cache import FeatureCache
    from h2r_bench.metrics.fvd import I3DFeatureExtractor

    cache = FeatureCache(default_cache_dir())
    key = split.manifest_hash.replace(":", "-")
    dataset = PairedClipDataset(split.root)
    extractor = None
    rows = []
    for clip_id in tqdm(clip_ids, desc=f"reference features of {split.name}", unit="clip"):
        real = cache.get(key, clip_id)
        if real is None:
            extractor = extractor or I3DFeatureExtractor(device=device)
            real = extractor(dataset.video(clip_id)[None])[0]
            cache.put(key, clip_id, real)
        rows.append(real)
    return np.stack(rows)
