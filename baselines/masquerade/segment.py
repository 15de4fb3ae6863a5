"""Stage 2, segment: the hand + forearm mask of every frame.

Default (``KeypointSegmenter``): the convex hull of the 21 keypoints plus a forearm band from the
wrist away from the fingers (the forearm and sleeve run out of the frame toward the person),
refined by colour with OpenCV's GrabCut (band = probable foreground, outside a wide margin =
background), then dilated so no rim of skin survives the inpainting. ``GroundTruthMask`` takes the
split's ``human_mask`` (dilated by one pixel). SAM2 plugs in as ``segment=module:Class`` with the
same ``__call__``.
"""

from __future__ import annotations

import numpy as np

from h2r_bench.errors import ModelError


def _disk(radius: int) -> np.ndarray:
    import cv2

    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def keypoint_region(kp2d: np.ndarray, height: int, width: int, forearm_lengths: float = 4.0) -> np.ndarray:
    """(H, W) uint8 mask: hull of the keypoints plus a forearm band reaching ``forearm_lengths`` palms back."""
    import cv2

    mask = np.zeros((height, width), np.uint8)
    pts = kp2d.astype(np.float32)
    cv2.fillConvexPoly(mask, cv2.convexHull(pts).astype(np.int32), 1)
    wrist, middle = pts[0], pts[9]
    axis = wrist - middle
    palm = float(np.linalg.norm(axis))
    if palm > 1.0:
        axis /= palm
        normal = np.array([-axis[1], axis[0]])
        half = 0.45 * max(palm, float(np.linalg.norm(pts[5] - pts[17])))
        end = wrist + axis * palm * forearm_lengths
        band = np.array([wrist + normal * half, wrist - normal * half, end - normal * half * 1.3, end + normal * half * 1.3])
        cv2.fillConvexPoly(mask, band.astype(np.int32), 1)
    return mask


class KeypointSegmenter:
    """Hull of keypoints + forearm band, GrabCut colour refinement, dilation."""

    name = "keypoints"

    def __init__(self, dilate: int = 5, refine: bool = True, margin: int = 12):
        self.dilate, self.refine, self.margin = dilate, refine, margin

    def __call__(self, video: np.ndarray, hands: dict, privileged: dict | None = None) -> np.ndarray:
        import cv2

        num, height, width = video.shape[:3]
        masks = np.zeros((num, height, width), bool)
        for t in range(num):
            region = np.zeros((height, width), np.uint8)
            for track in hands.values():
                if track.present[t]:
                    region |= keypoint_region(track.kp2d[t], height, width)
            if not region.any():
                continue
            if self.refine:
                region = self._grabcut(video[t], region)
            masks[t] = cv2.dilate(region, _disk(self.dilate)).astype(bool)
        return masks

    def _grabcut(self, frame: np.ndarray, region: np.ndarray) -> np.ndarray:
        import cv2

        wide = cv2.dilate(region, _disk(self.margin))
        gc = np.where(wide > 0, cv2.GC_PR_BGD, cv2.GC_BGD).astype(np.uint8)
        gc[region > 0] = cv2.GC_PR_FGD
        gc[cv2.erode(region, _disk(3)) > 0] = cv2.GC_PR_FGD
        bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
        try:
            cv2.grabCut(np.ascontiguousarray(frame[..., ::-1]), gc, None, bgd, fgd, 2, cv2.GC_INIT_WITH_MASK)
        except cv2.error:
            return region
        refined = ((gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)).astype(np.uint8)
        # GrabCut may drop the whole hand on low contrast: keep the hull where it lost too much
        return refined if refined.sum() > 0.5 * region.sum() else region


class GroundTruthMask:
    """The split's ``human_mask`` (T, H, W) bool, dilated by ``dilate`` pixels."""

    name = "gt"

    def __init__(self, dilate: int = 1):
        self.dilate = dilate

    def __call__(self, video: np.ndarray, hands: dict, privileged: dict | None = None) -> np.ndarray:
        import cv2

        if not privileged or "human_mask" not in privileged:
            raise ModelError("masquerade-gt-pose needs the split's human_mask extra (a sim split)")
        masks = np.asarray(privileged["human_mask"], dtype=np.uint8)
        if self.dilate <= 0:
            return masks.astype(bool)
        kernel = _disk(self.dilate)
        return np.stack([cv2.dilate(m, kernel) for m in masks]).astype(bool)


def hand_masks(video: np.ndarray) -> np.ndarray:
    """(T, H, W) bool hand + forearm masks of a human video from the default stages (MediaPipe keypoints,
    then ``KeypointSegmenter``), for tools that need only the mask (the edit-api adapter's ``mask=hand``).
    The camera is the documented default field of view: only the 2-D keypoints matter here."""
    from h2r_bench.baselines.masquerade.hands import MediaPipeHands
    from h2r_bench.calibration import default_calibration

    height, width = video.shape[1:3]
    tracks = MediaPipeHands()(video, default_calibration(width, height))
    return KeypointSegmenter()(video, tracks)
