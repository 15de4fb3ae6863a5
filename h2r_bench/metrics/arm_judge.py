"""h2r-bench's own arm-appearance judge: does the arm in a generated frame look like the reference robot's?

Not the paper's CLIP or DreamSim component: a small image-embedding network trained by h2r-bench on sim renders
(`python -m h2r_bench.metrics.train_arm_judge`), so that embodiment consistency has a component that ships and
never needs a download. It embeds a crop around the embodiment (:func:`embodiment_crops`) into a unit vector;
crops of the same embodiment (the Panda) embed close, crops of a human hand and forearm, or of the scene with no
robot in it, far away. A clip's ``arm_similarity`` is the mean over the sampled frames of ``(cos + 1) / 2``
between the generated crop's and the reference crop's embeddings, on [0, 1].

**Crops** (also what CLIP and DreamSim embed): in frame ``t`` the bounding box of the reference robot's mask
(sim splits store it, ``extras/<clip_id>.npz: robot_mask``), widened by ``MARGIN`` on each side, made square
(the longer side), clipped to the frame, and the *same* box cut from the generated and the reference frame, so
that what is compared is what stands where the robot should be. Frames whose mask is empty (an egocentric
camera looking away) are skipped. A split without masks (real-format splits) places the boxes around where the
reference robot frame differs from the same clip's human frame (:func:`difference_masks`), the whole frame where
the two do not differ at all (docs/metrics.md measures both regimes).

Weights: ``weights/arm-judge.safetensors`` beside this module (format ``h2r-bench.arm-judge/1``; the config and
the training record, command included, in the metadata).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

WEIGHTS = Path(__file__).parent / "weights" / "arm-judge.safetensors"
FORMAT = "h2r-bench.arm-judge/1"
MARGIN = 0.15  # of the box's size, on each side
CLASSES = ("robot", "human", "scene", "junk")  # training labels: the Panda, a human hand/forearm, the scene
# without the robot, and synthetic crops that show no image (one colour, noise, gradients)


def mask_box(mask: np.ndarray, margin: float = MARGIN) -> tuple[int, int, int, int] | None:
    """Square box ``(x0, y0, x1, y1)`` (x1, y1 exclusive) around a (H, W) bool mask, widened by ``margin``; None if empty."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return None
    h, w = mask.shape
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    side = max(x1 - x0, y1 - y0) * (1 + 2 * margin)
    side = int(min(max(side, 16), min(h, w)))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    bx0 = int(round(min(max(cx - side / 2, 0), w - side)))
    by0 = int(round(min(max(cy - side / 2, 0), h - side)))
    return bx0, by0, bx0 + side, by0 + side


REGION_DIFF = 32  # grey levels (any channel) by which the reference robot frame differs from the human frame
REGION_OPEN_PX = 5  # opening that removes the codec's isolated differences


def difference_masks(robot: np.ndarray, human: np.ndarray) -> np.ndarray:
    """(T, H, W) bool: where the reference robot video differs from the same clip's human video, frame by frame.

    A split without robot masks (real-format: mp4s and task text only) still places the embodiment crops: the two
    videos of a pair show one scene and differ where the embodiments are (the robot, and the hand it replaces).
    On the sim splits' real-format views this box holds the reference robot's mask box (docs/metrics.md).
    """
    import cv2

    kernel = np.ones((REGION_OPEN_PX, REGION_OPEN_PX), np.uint8)
    diff = np.abs(robot.astype(np.int16) - human.astype(np.int16)).max(axis=-1) > REGION_DIFF
    return np.stack([cv2.morphologyEx(d.astype(np.uint8), cv2.MORPH_OPEN, kernel) > 0 for d in diff])


def crop(frame: np.ndarray, box: tuple[int, int, int, int] | None, size: int) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 cut to ``box`` (the whole frame when None) and area-resized to ``size`` x ``size``."""
    import cv2

    x0, y0, x1, y1 = box if box is not None else (0, 0, frame.shape[1], frame.shape[0])
    return cv2.resize(np.ascontiguousarray(frame[y0:y1, x0:x1]), (size, size), interpolation=cv2.INTER_AREA)


def embodiment_crops(pred: np.ndarray, ref: np.ndarray, masks: np.ndarray | None, frames: np.ndarray,
                     size: int) -> tuple[np.ndarray, np.ndarray]:
    """The same boxes cut from the generated and the reference clip: (N, size, size, 3) uint8 each.

    ``masks``: the reference robot's (T, H, W) bool masks, or None (whole frames). Frames with an empty mask are
    skipped; when every sampled frame's is empty, the whole frames are used.
    """
    boxes = [(t, mask_box(masks[t]) if masks is not None else None) for t in frames]
    if masks is not None:
        kept = [(t, b) for t, b in boxes if b is not None]
        boxes = kept or [(t, None) for t in frames]
    a = np.stack([crop(pred[t], b, size) for t, b in boxes])
    b = np.stack([crop(ref[t], box, size) for t, box in boxes])
    return a, b


@dataclass(frozen=True)
class ArmJudgeConfig:
    size: int = 64  # input crop, pixels
    channels: tuple[int, ...] = (24, 48, 96, 160)
    embed: int = 32

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> ArmJudgeConfig:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def build(config: ArmJudgeConfig):
    """The network: per stage two 3x3 conv-BN-ReLU (the first strided), global average pool, linear, L2 norm."""
    import torch
    from torch import nn

    class ArmJudge(nn.Module):
        def __init__(self):
            super().__init__()
            self.config = config
            layers, cin = [], 3
            for cout in config.channels:
                layers += [nn.Conv2d(cin, cout, 3, 2, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
                           nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
                cin = cout
            self.features = nn.Sequential(*layers)
            self.head = nn.Linear(cin, config.embed)
            self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1) * 255)
            self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1) * 255)

        def forward(self, crops: torch.Tensor) -> torch.Tensor:
            """uint8 or float (N, size, size, 3) in 0..255 -> unit embeddings (N, embed)."""
            x = (crops.permute(0, 3, 1, 2).float() - self.mean) / self.std
            x = self.features(x).mean(dim=(2, 3))
            return torch.nn.functional.normalize(self.head(x), dim=-1)

    return ArmJudge()


def save(path: Path, net, record: dict) -> Path:
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tensors = {k: v.detach().contiguous() for k, v in net.state_dict().items()}
    try:
        save_file(tensors, str(tmp), metadata={"format": FORMAT, "config": json.dumps(net.config.to_dict()),
                                               "training": json.dumps(record)})
        from h2r_bench.atomic import current_umask

        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load(path: str | Path | None = None):
    """The judge of a safetensors file (default: the shipped one), in eval mode; a clear error for a bad file."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    from h2r_bench.errors import H2RError, WeightsUnavailableError

    path = Path(path) if path else WEIGHTS
    if not path.is_file():
        raise WeightsUnavailableError("arm judge", path, "Train it with `python -m h2r_bench.metrics.train_arm_judge`")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
        tensors = load_file(str(path))
    except Exception as err:  # safetensors' own error types for a damaged file
        raise H2RError(f"{path}: not a safetensors file ({err})") from err
    if meta.get("format") != FORMAT:
        raise H2RError(f"{path}: not an arm-judge weights file (format {meta.get('format')!r}, expected {FORMAT!r})")
    net = build(ArmJudgeConfig.from_dict(json.loads(meta["config"])))
    missing, unexpected = net.load_state_dict(tensors, strict=False)
    if missing or unexpected:
        raise H2RError(f"{path}: does not fit the arm judge (missing {missing[:3]}, unexpected {unexpected[:3]})")
    net.training_record = json.loads(meta.get("training", "{}"))
    return net.eval()


def similarity(net, pred_crops: np.ndarray, ref_crops: np.ndarray) -> float:
    """Mean ``(cos + 1) / 2`` of the embeddings of paired crops (N, size, size, 3)."""
    import torch

    with torch.inference_mode():
        e = net(torch.from_numpy(np.concatenate([pred_crops, ref_crops])))
    n = len(pred_crops)
    cos = (e[:n] * e[n:]).sum(-1).double()
    return float(((cos + 1) / 2).clamp(0, 1).mean())
