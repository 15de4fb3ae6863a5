"""The sim splits (``SIM_SPLITS``) and ``generate_clips``, the generator behind ``h2r-bench data build-sim``.

A split fixes the camera rig, the kitchens (layout + texture set) and lighting it draws from, a
default size and a default seed. Clip ``i`` of a split is derived from ``(seed, i, attempt)`` alone,
so any clip can be rebuilt on its own and two runs with the same seed give the same clips. Task ``i``
is ``TASK_NAMES[i % 4]``, so any four consecutive clips cover the four tasks. When the robot fails
(the simulator's success label is false) the clip is drawn again with the next attempt number, up to
``max_attempts``; failed attempts are counted (``on_attempt``, ``GenerationStats``, ``meta['attempts']``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from h2r_bench.dataset.record import PairedClip, check_clip_id
from h2r_bench.envs.catalog import KITCHENS, LIGHTINGS, SEEN_KITCHENS, UNSEEN_KITCHENS
from h2r_bench.envs.tasks import TASK_NAMES, TASKS
from h2r_bench.errors import SplitNotFoundError

MAX_ATTEMPTS = 6


@dataclass(frozen=True)
class SimSplit:
    """One sim split: where its clips come from and how many it has by default."""

    name: str
    camera: str  # "fixed" | "egocentric"
    num_clips: int
    seed: int
    kitchens: tuple[str, ...]
    lightings: tuple[str, ...]
    description: str
    seen: bool | None = None  # sim-epic seen / unseen kitchens; None where the split is not judged by kitchen
    tasks: tuple[str, ...] = TASK_NAMES

    @property
    def textures(self) -> tuple[str, ...]:
        return tuple(sorted({KITCHENS[k].textures for k in self.kitchens}))

    @property
    def layouts(self) -> tuple[str, ...]:
        return tuple(sorted({KITCHENS[k].layout for k in self.kitchens}))

    @property
    def id_prefix(self) -> str:
        return self.name.replace("/", "-")

    @property
    def is_train(self) -> bool:
        return self.name.endswith("/train")


_ALL_LIGHTS = tuple(LIGHTINGS)
SIM_SPLITS: MappingProxyType[str, SimSplit] = MappingProxyType(
    {
        s.name: s
        for s in (
            SimSplit("sim-h2r/train", "fixed", 200, 1100, SEEN_KITCHENS, _ALL_LIGHTS, "sim H&R-style pairs, fixed third-person camera: training"),
            SimSplit("sim-h2r/test", "fixed", 50, 1200, SEEN_KITCHENS, _ALL_LIGHTS, "sim H&R-style pairs, fixed third-person camera: test"),
            SimSplit("sim-h2r/tiny", "fixed", 4, 1300, SEEN_KITCHENS, _ALL_LIGHTS, "four fixed-camera clips (one per task), shipped in the repo"),
            SimSplit("sim-epic/train", "egocentric", 200, 2100, SEEN_KITCHENS, _ALL_LIGHTS, "sim EPIC-style pairs, moving head camera, seen kitchens: training"),
            SimSplit("sim-epic/seen", "egocentric", 50, 2200, SEEN_KITCHENS, _ALL_LIGHTS, "sim EPIC-style test on kitchens seen in training", seen=True),
            SimSplit("sim-epic/unseen", "egocentric", 50, 2300, UNSEEN_KITCHENS, _ALL_LIGHTS, "sim EPIC-style test on kitchens (layouts, textures) never in training", seen=False),
            SimSplit("sim-epic/tiny", "egocentric", 4, 2400, SEEN_KITCHENS, _ALL_LIGHTS, "four moving-camera clips (one per task), shipped in the repo"),
        )
    }
)


@dataclass
class GenerationStats:
    """Counts of one ``generate_clips`` run: clips kept, failed attempts, clip slots given up."""

    kept: int = 0
    failed_attempts: int = 0
    dropped_clips: int = 0
    failures_by_task: dict[str, int] = field(default_factory=dict)


def get_split(split: str) -> SimSplit:
    try:
        return SIM_SPLITS[split]
    except KeyError:
        import difflib

        near = difflib.get_close_matches(split, list(SIM_SPLITS), n=3)
        hint = f" Did you mean {', '.join(near)}?" if near else ""
        raise SplitNotFoundError(f"unknown sim split {split!r}; known: {', '.join(SIM_SPLITS)}.{hint}") from None


def clip_recipe(split: str | SimSplit, index: int, seed: int | None = None, attempt: int = 0):
    """The :class:`ClipRecipe` of clip ``index`` (attempt ``attempt``) of a split."""
    from h2r_bench.envs.paired import ClipRecipe

    spec = split if isinstance(split, SimSplit) else get_split(split)
    base = spec.seed if seed is None else int(seed)
    rng = np.random.default_rng([base, index, attempt])
    return ClipRecipe(
        task=spec.tasks[index % len(spec.tasks)],
        kitchen=spec.kitchens[int(rng.integers(len(spec.kitchens)))],
        lighting=spec.lightings[int(rng.integers(len(spec.lightings)))],
        camera=spec.camera,
        seed=int(rng.integers(2**31 - 1)),
    )


def generate_clips(
    split: str,
    num_clips: int | None = None,
    seed: int | None = None,
    on_attempt: Callable[[bool], None] | None = None,
    *,
    max_attempts: int = MAX_ATTEMPTS,
    stats: GenerationStats | None = None,
    start: int = 0,
) -> Iterator[PairedClip]:
    """Yield the clips of ``split`` (``num_clips`` of them by default the split's size), deterministically.

    ``on_attempt(kept)`` is called after every simulated attempt (True: the clip is kept). Clip ids
    are ``<split with '/' -> '-'>-<index:06d>``; a clip whose every attempt fails is skipped (its id is
    not used) and counted in ``stats.dropped_clips``.
    """
    from h2r_bench.envs.paired import make_clip, simulate

    spec = get_split(split)
    count = spec.num_clips if num_clips is None else int(num_clips)
    if count < 0:
        raise ValueError(f"num_clips must be >= 0, got {num_clips}")
    stats = stats if stats is not None else GenerationStats()
    base_seed = spec.seed if seed is None else int(seed)
    for index in range(start, start + count):
        for attempt in range(max_attempts):
            recipe = clip_recipe(spec, index, base_seed, attempt)
            sim = simulate(recipe)
            if on_attempt is not None:
                on_attempt(sim.success)
            if not sim.success:
                stats.failed_attempts += 1
                stats.failures_by_task[recipe.task] = stats.failures_by_task.get(recipe.task, 0) + 1
                continue
            clip_id = check_clip_id(f"{spec.id_prefix}-{index:06d}")
            meta = {
                "split": spec.name,
                "index": index,
                "split_seed": base_seed,
                "attempts": attempt + 1,
                "seen": spec.seen,
            }
            clip = make_clip(clip_id, recipe, meta, sim=sim)
            stats.kept += 1
            yield clip
            break
        else:
            stats.dropped_clips += 1


def task_texts() -> dict[str, str]:
    """Task name -> task text."""
    return {name: task.text for name, task in TASKS.items()}
