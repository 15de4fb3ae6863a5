"""Stage 3, inpaint: erase the hand from every frame.

Temporal background fill first: a masked pixel takes its value from the nearest frame in time
where that spot is not masked, after aligning that frame to this one (a homography from ORB
matches on unmasked pixels, chained over consecutive frames, when the camera moves; identity for a
still camera). What no frame shows is filled by OpenCV's Telea inpainting and counted as
*residue*. E2FGVI / ProPainter plug in as ``inpaint=module:Class`` with the same ``__call__``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class InpaintResult:
    frames: np.ndarray  # (T, H, W, 3) uint8, hand erased
    residue: np.ndarray  # (T,) pixels filled by spatial inpainting (seen in no other frame)
    masked: np.ndarray  # (T,) pixels to erase


def _homographies(video: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """(T-1, 3, 3): maps pixels of frame t+1 to frame t (identity where matching fails)."""
    import cv2

    orb = cv2.ORB_create(800)
    feats = []
    for frame, mask in zip(video, masks, strict=True):
        gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        keep = (~mask).astype(np.uint8) * 255
        feats.append(orb.detectAndCompute(gray, keep))
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    out = np.tile(np.eye(3), (len(video) - 1, 1, 1))
    for t in range(len(video) - 1):
        (ka, da), (kb, db) = feats[t], feats[t + 1]
        if da is None or db is None or len(ka) < 8 or len(kb) < 8:
            continue
        matches = matcher.match(da, db)
        if len(matches) < 8:
            continue
        src = np.float32([kb[m.trainIdx].pt for m in matches])
        dst = np.float32([ka[m.queryIdx].pt for m in matches])
        h, inliers = cv2.findHomography(src, dst, cv2.RANSAC, 2.0)
        if h is not None and inliers is not None and inliers.sum() >= 8:
            out[t] = h
    return out


class TemporalInpainter:
    """Nearest-in-time background fill (aligned when the camera moves) + cv2.inpaint for the residue."""

    name = "temporal"

    def __init__(self, window: int = 20, radius: int = 3):
        self.window, self.radius = window, radius

    def __call__(self, video: np.ndarray, masks: np.ndarray, still: bool | None = None) -> InpaintResult:
        import cv2

        num, height, width = masks.shape
        out = video.copy()
        residue = np.zeros(num, np.int64)
        masked = masks.reshape(num, -1).sum(axis=1)
        moving = still is not True and not self._looks_still(video, masks)
        steps = _homographies(video, masks) if moving else None
        for t in range(num):
            todo = masks[t].copy()
            if not todo.any():
                continue
            for offset in sorted(range(-self.window, self.window + 1), key=lambda o: (abs(o), o)):
                s = t + offset
                if offset == 0 or not 0 <= s < num:
                    continue
                if steps is None:
                    src, free = video[s], ~masks[s]
                else:
                    h = _chain(steps, t, s)
                    src = cv2.warpPerspective(video[s], h, (width, height), flags=cv2.INTER_LINEAR)
                    valid = cv2.warpPerspective(np.ones((height, width), np.uint8), h, (width, height), flags=cv2.INTER_NEAREST)
                    free = ~cv2.warpPerspective(masks[s].astype(np.uint8), h, (width, height), flags=cv2.INTER_NEAREST).astype(bool)
                    free &= valid.astype(bool)
                take = todo & free
                out[t][take] = src[take]
                todo &= ~take
                if not todo.any():
                    break
            if todo.any():
                residue[t] = int(todo.sum())
                out[t] = cv2.inpaint(np.ascontiguousarray(out[t]), todo.astype(np.uint8), self.radius, cv2.INPAINT_TELEA)
        return InpaintResult(out, residue, masked)

    @staticmethod
    def _looks_still(video: np.ndarray, masks: np.ndarray) -> bool:
        """Unmasked pixels of the first and last frame agree: a still camera (no alignment needed)."""
        free = ~(masks[0] | masks[-1])
        if free.sum() < 0.2 * free.size:
            return False
        diff = np.abs(video[0].astype(np.int16) - video[-1].astype(np.int16)).max(axis=-1)
        return float(np.mean(diff[free] > 12)) < 0.15


def _chain(steps: np.ndarray, t: int, s: int) -> np.ndarray:
    """Homography taking pixels of frame s to frame t (product of consecutive steps)."""
    h = np.eye(3)
    if s > t:
        for k in range(t, s):
            h = h @ steps[k]
    else:
        for k in range(t - 1, s - 1, -1):
            h = h @ np.linalg.inv(steps[k])
    return h
