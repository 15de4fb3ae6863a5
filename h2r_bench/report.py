"""Pictures of a run: a side-by-side preview video and a plot of the per-clip metric distributions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from h2r_bench.dataset.loader import PairedClipDataset
from h2r_bench.predictions import load_prediction
from h2r_bench.protocol import PROTOCOL
from h2r_bench.video import write_video


def _label(frames: np.ndarray, text: str) -> np.ndarray:
    import cv2

    frames = frames.copy()
    for frame in frames:
        cv2.rectangle(frame, (0, 0), (8 + 9 * len(text), 20), (0, 0, 0), -1)
        cv2.putText(frame, text, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return frames


def side_by_side(human: np.ndarray, generated: np.ndarray, reference: np.ndarray, title: str = "") -> np.ndarray:
    """(T, H, 3W, 3) frames: human | generated | reference, each labelled."""
    panels = [_label(human, f"human {title}".strip()), _label(generated, "generated"), _label(reference, "reference")]
    return np.concatenate(panels, axis=2)


def write_preview(split, pred_dir: Path, clip_ids: list[str], path: Path) -> Path | None:
    """One video of ``clip_ids`` one after the other, each as human | generated | reference."""
    if not clip_ids:
        return None
    dataset = PairedClipDataset(split.root)
    parts = []
    for clip_id in clip_ids:
        clip = dataset.clip(clip_id)
        parts.append(side_by_side(clip.human, load_prediction(pred_dir, clip_id, resample=True), clip.robot, clip_id))
    return write_video(path, np.concatenate(parts), fps=PROTOCOL.fps, lossless=False)


def plot_per_clip(result: dict[str, Any], path: Path) -> Path:
    """Strip + box plot per metric of the per-clip values, with the mean and its 95% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from h2r_bench.metrics.registry import METRICS

    rows = result["per_clip"]
    shown = [(k, m.header + (f" ({m.unit})" if m.unit and m.unit not in m.label else ""))
             for k, m in METRICS.items() if m.per_clip and rows and k in rows[0]]
    cols = min(len(shown), 5)
    nrows = -(-len(shown) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.0 * cols, 3.0 * nrows + 0.4), squeeze=False)
    for ax in axes.flat[len(shown):]:
        ax.set_visible(False)
    rng = np.random.default_rng(0)
    for ax, (key, label) in zip(axes.flat, shown):
        values = np.array([r[key] for r in rows])
        ax.boxplot(values, widths=0.5, showfliers=False)
        ax.scatter(1 + rng.uniform(-0.12, 0.12, len(values)), values, s=14, alpha=0.7, color="tab:blue")
        agg = result["aggregates"].get(key) or {}
        if agg.get("value") is not None:
            ax.axhline(agg["value"], color="tab:red", lw=1)
            if agg.get("ci95"):
                ax.axhspan(*agg["ci95"], color="tab:red", alpha=0.12)
        if (agg.get("floor") or {}).get("value") is not None:
            ax.axhline(agg["floor"]["value"], color="tab:green", lw=1, ls="--", label="reference video")
            ax.legend(fontsize=7, loc="best")
        ax.set_title(label, fontsize=9)
        ax.set_xticks([])
    fvd = result["aggregates"].get("fvd", {}).get("value")
    fig.suptitle(f"{result['model']['name']} on {result['split']} ({result['mode']}), {len(rows)} clips"
                 + (f", FVD {METRICS['fvd'].format(fvd)}" if fvd is not None else ""), fontsize=10)
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
